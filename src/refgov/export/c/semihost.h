/* semihost.h: the ARM semihosting calls refgov's replay needs (bkpt 0xab, AArch32). */
#ifndef REFGOV_SEMIHOST_H
#define REFGOV_SEMIHOST_H

#include <stddef.h>

/* Open a host file; mode 1 = "rb", 5 = "wb". Returns a handle, or -1. */
int refgov_semihost_open(const char *path, int mode);
/* Read or write len bytes; return the number of bytes NOT transferred (0 on success). */
int refgov_semihost_read(int handle, void *buffer, size_t len);
int refgov_semihost_write(int handle, const void *buffer, size_t len);
int refgov_semihost_close(int handle);
/* End the emulation: status 0 is success (ADP_Stopped_ApplicationExit), anything else fails. */
void refgov_semihost_exit(int status) __attribute__((noreturn));

#endif
