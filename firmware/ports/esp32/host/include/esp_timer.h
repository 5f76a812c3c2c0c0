/* esp_timer.h (ESP-IDF 4.4, as in Arduino-ESP32 2.0.14): the call main.cpp uses. */
#ifndef EG_HOST_ESP_TIMER_H
#define EG_HOST_ESP_TIMER_H
#include <stdint.h>
#ifdef __cplusplus
extern "C" {
#endif
int64_t esp_timer_get_time(void); /* microseconds since boot */
#ifdef __cplusplus
}
#endif
#endif
