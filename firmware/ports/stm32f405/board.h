/*
 * board.h -- what main.c needs from a build variant: board_hw.c (the real board) or
 * board_qemu.c (QEMU netduinoplus2 with simulated sensors).
 */
#ifndef STM32_BOARD_H
#define STM32_BOARD_H

#include <stdbool.h>

#include "eg_glove.h"
#include "sys.h"

/* Fill the sensor buses, storage, CAN, node id, board name, and (QEMU) the options the
 * test launcher passed in. Called before eg_glove_init. */
void board_setup(eg_glove_config_t *gc, const sys_clocks_t *clk);
/* Called every loop: received CAN frames (board), scheduled faults (QEMU). */
void board_poll(eg_glove_t *g);
/* Something waits that board_poll must handle now (then the loop does not sleep). */
bool board_pending(void);
/* The clocks changed while running (HSE failure, sys_clock_failed): retime the sensor
 * buses, and stop CAN if its bit timing cannot tolerate the clock now running, as an
 * HSI-only start refuses it. */
void board_clock_changed(eg_glove_t *g, const sys_clocks_t *clk);

#endif /* STM32_BOARD_H */
