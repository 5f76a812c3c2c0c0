/*
 * eg_can.h -- the CAN mapping of protocol/SPEC.md section 7: classic CAN 2.0A frames for
 * samples, status, identify and command answers, and the reassembly of host commands.
 */
#ifndef EG_CAN_H
#define EG_CAN_H
#include <stdbool.h>
#include <stdint.h>

#include "eg_port.h"
#include "eg_proto.h"

/* Functions: id = function << 7 | node (SPEC 7.1). */
#define EG_CAN_F_COMMAND        1u
#define EG_CAN_F_RESPONSE       2u
#define EG_CAN_F_QUAT_HAND      3u
#define EG_CAN_F_QUAT_FOREARM   4u
#define EG_CAN_F_TIME           5u
#define EG_CAN_F_STATUS_GLOVE   6u
#define EG_CAN_F_STATUS_HAND    7u
#define EG_CAN_F_STATUS_FOREARM 8u
#define EG_CAN_F_IDENTIFY       9u

#define EG_CAN_NODE_MIN 1u
#define EG_CAN_NODE_MAX 127u
#define EG_CAN_WRITE_OFFSETS_SEGMENTS 6u  /* 4 offset bytes per COMMAND segment */
#define EG_CAN_ACK_OFFSETS_SEGMENTS 8u    /* 3 offset bytes per RESPONSE segment */

static inline uint16_t eg_can_id(uint8_t function, uint8_t node)
{
    return (uint16_t)(((uint16_t)function << 7) | (node & 0x7Fu));
}

/* Encoders. Each returns the number of frames the port refused (0: all queued). */
unsigned eg_can_send_sample(const eg_can_t *can, uint8_t node, const eg_sample_t *m);
unsigned eg_can_send_status(const eg_can_t *can, uint8_t node, const eg_status_t *m);
unsigned eg_can_send_identify(const eg_can_t *can, uint8_t node, const eg_identify_t *m);
unsigned eg_can_send_ack(const eg_can_t *can, uint8_t node, uint8_t token, uint8_t command);
unsigned eg_can_send_nack(const eg_can_t *can, uint8_t node, const eg_nack_t *nack);
unsigned eg_can_send_offsets(const eg_can_t *can, uint8_t node, uint8_t token, uint8_t command,
                             uint8_t sensor, const uint8_t offsets[EG_OFFSETS_LEN]);

/* Reassembly of a segmented WRITE_OFFSETS (SPEC 7.4, "Segmented commands"). `answered`
 * remembers the token of a sequence already NACKed, whose later segments are ignored;
 * `abandoned` holds the NACK owed to a sequence another command cut short. */
typedef struct {
    bool active;
    uint8_t token, sensor, next_segment;
    uint8_t offsets[EG_OFFSETS_LEN];
    bool answered_valid;
    uint8_t answered_token;
    bool abandoned_valid;
    eg_nack_t abandoned;
} eg_can_rx_t;

typedef enum {
    EG_CAN_RX_IGNORED = 0, /* not a COMMAND frame for this node */
    EG_CAN_RX_PENDING,     /* a WRITE_OFFSETS segment was stored; more to come */
    EG_CAN_RX_COMMAND,     /* `cmd` holds a complete, validated command */
    EG_CAN_RX_NACK,        /* `nack` holds the answer */
} eg_can_rx_result_t;

/* The NACK owed to a WRITE_OFFSETS sequence that the last parsed frame abandoned (send it
 * before acting on that frame's result); false if none. */
bool eg_can_take_abandoned(eg_can_rx_t *st, eg_nack_t *nack);

eg_can_rx_result_t eg_can_parse_command(eg_can_rx_t *st, uint8_t node, uint16_t id,
                                        const uint8_t *data, uint8_t dlc, eg_command_t *cmd,
                                        eg_nack_t *nack);
#endif
