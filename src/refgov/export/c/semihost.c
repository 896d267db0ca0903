/* semihost.c: ARM semihosting through bkpt 0xab (operation in r0, parameter block in r1). */
#include "semihost.h"

#include <stdint.h>

enum { SYS_OPEN = 0x01, SYS_CLOSE = 0x02, SYS_WRITE = 0x05, SYS_READ = 0x06, SYS_EXIT = 0x18 };

static int semihost_call(int operation, void *block)
{
    register int r0 __asm__("r0") = operation;
    register void *r1 __asm__("r1") = block;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

static size_t string_length(const char *s)
{
    size_t n = 0;
    while (s[n])
        ++n;
    return n;
}

int refgov_semihost_open(const char *path, int mode)
{
    uintptr_t block[3] = {(uintptr_t)path, (uintptr_t)mode, (uintptr_t)string_length(path)};
    return semihost_call(SYS_OPEN, block);
}

int refgov_semihost_read(int handle, void *buffer, size_t len)
{
    uintptr_t block[3] = {(uintptr_t)handle, (uintptr_t)buffer, (uintptr_t)len};
    return semihost_call(SYS_READ, block);
}

int refgov_semihost_write(int handle, const void *buffer, size_t len)
{
    uintptr_t block[3] = {(uintptr_t)handle, (uintptr_t)buffer, (uintptr_t)len};
    return semihost_call(SYS_WRITE, block);
}

int refgov_semihost_close(int handle)
{
    uintptr_t block[1] = {(uintptr_t)handle};
    return semihost_call(SYS_CLOSE, block);
}

void refgov_semihost_exit(int status)
{
    /* AArch32 SYS_EXIT takes the reason code itself: ApplicationExit (0x20026) means success;
     * QEMU turns any other reason into exit status 1. */
    semihost_call(SYS_EXIT, (void *)(uintptr_t)(status == 0 ? 0x20026u : 0x20023u));
    for (;;) {
    }
}
