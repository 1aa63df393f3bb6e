/* The messages and refusals of a model (native_model.h): shared by the FMI layer and
 * the direct entry points the tests call. */
#include <stdarg.h>
#include <stdio.h>

#include "native_model.h"

void nm_message(NmContext *ctx, const char *fmt, ...)
{
    NmMessages *m = ctx->messages;
    va_list ap;
    if (m->count >= NM_MAX_MESSAGES) {
        m->dropped++;
        return;
    }
    va_start(ap, fmt);
    vsnprintf(m->text[m->count], NM_MESSAGE_LENGTH, fmt, ap);
    va_end(ap);
    m->count++;
}

int nm_fail(NmContext *ctx, int status, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(ctx->error, NM_ERROR_LENGTH, fmt, ap);
    va_end(ap);
    return status;
}
