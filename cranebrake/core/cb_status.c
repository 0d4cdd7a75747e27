/* The reason-buffer convention of cb_status.h. */
#include "cb_status.h"

/* Copies text into the caller's buffer, truncated to reason_size - 1 characters and NUL-terminated. */
void cb_set_reason(char *reason, size_t reason_size, const char *text)
{
    size_t i = 0;
    if (reason == NULL || reason_size == 0)
        return;
    for (; text[i] != '\0' && i + 1 < reason_size; ++i)
        reason[i] = text[i];
    reason[i] = '\0';
}
