/* Preferences.h (Arduino-ESP32 2.0.14, libraries/Preferences): the members main.cpp uses,
 * with the release's signatures. NVS semantics: a key holds what was last put. */
#ifndef EG_HOST_PREFERENCES_H
#define EG_HOST_PREFERENCES_H
#include <stddef.h>
#include <stdint.h>

class Preferences {
public:
    Preferences();
    ~Preferences();
    bool begin(const char *name, bool readOnly = false, const char *partition_label = NULL);
    void end();
    bool clear();
    bool remove(const char *key);
    size_t putBytes(const char *key, const void *value, size_t len);
    size_t getBytesLength(const char *key);
    size_t getBytes(const char *key, void *buf, size_t maxLen);

private:
    bool _started;
    bool _readOnly;
    char _name[16];
};
#endif
