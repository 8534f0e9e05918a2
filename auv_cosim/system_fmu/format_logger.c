/*
 * The fmi2CallbackLogger a system FMU gives its inner FMUs: it formats the
 * printf-style message with its variadic arguments (which a ctypes callback
 * cannot read) and forwards the text to the system FMU's Python logger. Compiled
 * with auv_cosim/master/master_loop.c into the library the system FMU ships.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

typedef void (*text_logger)(void *context, const char *instance, int status, const char *category,
                            const char *text);

typedef struct {
    text_logger forward;
    void *context;
} logger_environment;

void format_logger(void *environment, const char *instance, int status, const char *category,
                   const char *message, ...)
{
    const logger_environment *env = (const logger_environment *)environment;
    char fixed[1024];
    char *text = fixed;
    va_list args;
    va_start(args, message);
    int length = vsnprintf(fixed, sizeof fixed, message ? message : "", args);
    va_end(args);
    if (length < 0) {
        fixed[0] = '\0';
    } else if (length >= (int)sizeof fixed && (text = malloc((size_t)length + 1)) != NULL) {
        va_start(args, message);
        vsnprintf(text, (size_t)length + 1, message, args);
        va_end(args);
    }
    env->forward(env->context, instance, status, category, text ? text : fixed);
    if (text != NULL && text != fixed) free(text);
}
