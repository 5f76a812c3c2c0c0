/* egv_check.h -- checks shared by the vector tests (include after cmocka.h). */
#ifndef EGV_CHECK_H
#define EGV_CHECK_H
#include "eg_proto.h"

/* A parsed command equals the one a vector expects, field by field. */
static inline void egv_check_command(const eg_command_t *got, const eg_command_t *want)
{
    assert_int_equal(got->type, want->type);
    assert_int_equal(got->token, want->token);
    assert_int_equal(got->sensor, want->sensor);
    assert_int_equal(got->placement, want->placement);
    assert_int_equal(got->rate_hz, want->rate_hz);
    assert_memory_equal(got->offsets, want->offsets, EG_OFFSETS_LEN);
}
#endif
