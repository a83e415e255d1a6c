/*
 * The importer's fmi2CallbackLogger.
 *
 * fmi2CallbackLogger is variadic (printf-style), which stable Rust cannot define, so this shim
 * formats the message with vsnprintf and hands the finished text to a Rust sink. The sink is
 * found through the component environment: the host passes a pointer to a struct whose first
 * member is the sink function (see src/import/logger.rs, `LoggerEnv`, which is #[repr(C)] with
 * the sink first). No global state, so several instances and FMUs log independently.
 */
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>

typedef void (*fmi2rs_log_sink)(void *env, const char *instance_name, int status,
                                const char *category, const char *message);

struct fmi2rs_logger_env {
    fmi2rs_log_sink sink;
    /* followed by Rust-only fields */
};

/* Messages shorter than this are formatted without a heap allocation. */
#define FMI2RS_STACK_BUFFER 1024

void fmi2rs_import_logger(void *env, const char *instance_name, int status,
                          const char *category, const char *message, ...)
{
    fmi2rs_log_sink sink;
    char stack_buffer[FMI2RS_STACK_BUFFER];
    va_list args;
    va_list args_again;
    int needed;

    if (env == NULL) {
        /* A non-conforming FMU that did not pass back our componentEnvironment: there is no
         * instance to attribute the message to and no sink to call. */
        return;
    }
    sink = ((const struct fmi2rs_logger_env *)env)->sink;
    if (sink == NULL) {
        return;
    }
    if (message == NULL) {
        sink(env, instance_name, status, category, NULL);
        return;
    }

    va_start(args, message);
    va_copy(args_again, args);
    needed = vsnprintf(stack_buffer, sizeof stack_buffer, message, args);
    va_end(args);

    if (needed < 0) {
        /* The format itself is broken: pass it on verbatim rather than lose the message. */
        sink(env, instance_name, status, category, message);
    } else if ((size_t)needed < sizeof stack_buffer) {
        sink(env, instance_name, status, category, stack_buffer);
    } else {
        /* Long message: vsnprintf told us its exact length; format it again into the heap. */
        char *heap_buffer = (char *)malloc((size_t)needed + 1);
        if (heap_buffer != NULL) {
            vsnprintf(heap_buffer, (size_t)needed + 1, message, args_again);
            sink(env, instance_name, status, category, heap_buffer);
            free(heap_buffer);
        } else {
            /* Out of memory: the truncated text is better than nothing. */
            sink(env, instance_name, status, category, stack_buffer);
        }
    }
    va_end(args_again);
}
