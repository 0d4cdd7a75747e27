/* Status codes and the reason-buffer convention shared by every function of the C core.

   Every core function returns a cb_status. Where a failure has a useful explanation, the function takes
   `char *reason, size_t reason_size`: a caller buffer (CB_REASON_SIZE is enough for every message) that
   receives a NUL-terminated message, truncated to fit; reason may be NULL. The buffer is written on every
   call ("" on success), so a caller never reads a stale message. */
#ifndef CB_STATUS_H
#define CB_STATUS_H

#include <stddef.h>

typedef enum {
    CB_OK = 0,        /* the call did its job (an LP's own verdict is reported separately) */
    CB_EINVAL = 1,    /* an argument is out of range (dimensions, NULL pointers, row indices) */
    CB_ENOSPACE = 2,  /* the caller's workspace is too small or misaligned */
    CB_EFAIL = 3      /* a numerical method failed (an integration, a non-finite result): the reason says which */
} cb_status;

#define CB_REASON_SIZE 160

/* Copies `text` into reason[0 .. reason_size) (truncated, NUL-terminated); nothing when reason is NULL. */
void cb_set_reason(char *reason, size_t reason_size, const char *text);

#endif
