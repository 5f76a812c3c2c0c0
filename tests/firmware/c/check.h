/* The STM32 port's host tests' one assertion: count every check, report each failure
 * with its line and go on (these tests print "N checks, M failures" at the end). */
#ifndef EG_TEST_CHECK_H
#define EG_TEST_CHECK_H

#include <stdio.h>

static int g_checks;
static int g_failures;
#define CHECK(cond)                                                                \
    do {                                                                           \
        g_checks++;                                                                \
        if (!(cond)) {                                                             \
            g_failures++;                                                          \
            fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
        }                                                                          \
    } while (0)

#endif
