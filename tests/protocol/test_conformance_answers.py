"""The conformance kit's "every command answered by exactly one ACK or NACK" (SPEC §4),
judged on a link's frames without a device: a second answer with a host token counts
however late it comes, until the token is used again; token 0 (BAD_FRAME) within the
ask's own window."""

from __future__ import annotations

from ergoglove import conformance as kit


class FakeSerial:
    """Stands in for the port: the frames the 'device' sends are put on the link by hand."""

    def __init__(self, link: kit.Link, answers: dict[int, list[kit.Frame]]) -> None:
        self.link = link
        self.answers = answers  # ask number -> frames the device sends in reply

    def write(self, data: bytes) -> None:
        self.link.frames.extend(self.answers.pop(min(self.answers), []))

    def flush(self) -> None:
        pass


def answer(token: int, nack: bool = False) -> kit.Frame:
    body = bytes([token, kit.C_IDENTIFY]) + (b"\x01\x00" if nack else b"")
    return kit.Frame(1, kit.T_NACK if nack else kit.T_ACK, body, 0.0, True)


def run(replies: list[list[kit.Frame]], tokens: list[int], late: list[kit.Frame]
        ) -> tuple[list[int], list[str]]:
    link = kit.Link("loop://")
    link._ser = FakeSerial(link, dict(enumerate(replies)))  # type: ignore[assignment]
    c = kit.Conformance(link, answer_timeout=0.05)
    for t in tokens:
        c.ask(f"token {t}", b"", t, linger=0.0)
    link.frames.extend(late)  # what arrives after the last ask
    counts = c.answer_counts(linger=0.0)
    c.answer_checks()
    return counts, [r.detail for r in c.results if not r.ok]


def test_one_answer_each_passes() -> None:
    counts, failed = run([[answer(token=1)], [answer(token=2)]], [1, 2], [])
    assert counts == [1, 1] and failed == []


def test_a_late_second_answer_is_counted_against_its_command() -> None:
    # the duplicate of token 1 comes after token 2's answer: still token 1's second
    counts, failed = run([[answer(token=1)], [answer(token=2), answer(token=1)]], [1, 2],
                         [answer(token=2)])
    assert counts == [2, 2]
    assert failed and "token 1" in failed[0] and "token 2" in failed[0]


def test_a_reused_token_ends_the_earlier_window() -> None:
    counts, failed = run([[answer(token=7)], [answer(token=7)]], [7, 7], [])
    assert counts == [1, 1] and failed == []


def test_token_0_is_judged_in_its_own_window() -> None:
    # a BAD_FRAME NACK (token 0) after the ask returned belongs to whatever bad frame
    # came later, not to this one
    bad = answer(token=0, nack=True)
    counts, failed = run([[bad], [bad]], [0, 0], [bad])
    assert counts == [1, 1] and failed == []
    counts, failed = run([[bad, bad]], [0], [])
    assert counts == [2] and failed


def test_an_unanswered_command_is_reported() -> None:
    counts, failed = run([[answer(token=1)], []], [1, 2], [answer(token=2)])
    assert counts == [1, 1]  # its answer came too late to be one
    assert failed and "none: ['token 2']" in failed[0]
