/* replay.c: run refgov_step on recorded inputs, one record at a time, and write its answers.
 *
 * Input  "in.bin":  records of x[REFGOV_NX], v_prev[REFGOV_NV], v_nom[REFGOV_NV] (refgov_real).
 * Output "out.bin": records of v[REFGOV_NV], kappa, admissible (as refgov_real 0 or 1).
 * Native byte order. Built for the Cortex-M7 with REFGOV_SEMIHOSTING (files on the host via
 * semihosting), and for the host without it (stdio), so that the same inputs give comparable
 * outputs on both. Returns 0 on success.
 */
#include "refgov_governor.h"

#define REFGOV_IN (2 * REFGOV_NV + REFGOV_NX)
#define REFGOV_OUT (REFGOV_NV + 2)

#ifdef REFGOV_SEMIHOSTING
#include "semihost.h"
typedef int refgov_file;
static int open_in(refgov_file *f) { *f = refgov_semihost_open("in.bin", 1); return *f != -1; }
static int open_out(refgov_file *f) { *f = refgov_semihost_open("out.bin", 5); return *f != -1; }
static int read_record(refgov_file f, refgov_real *r)
{
    return refgov_semihost_read(f, r, sizeof(refgov_real) * REFGOV_IN) == 0;
}
static int write_record(refgov_file f, const refgov_real *r)
{
    return refgov_semihost_write(f, r, sizeof(refgov_real) * REFGOV_OUT) == 0;
}
static void close_file(refgov_file f) { refgov_semihost_close(f); }
#else
#include <stdio.h>
typedef FILE *refgov_file;
static int open_in(refgov_file *f) { *f = fopen("in.bin", "rb"); return *f != NULL; }
static int open_out(refgov_file *f) { *f = fopen("out.bin", "wb"); return *f != NULL; }
static int read_record(refgov_file f, refgov_real *r)
{
    return fread(r, sizeof(refgov_real), REFGOV_IN, f) == REFGOV_IN;
}
static int write_record(refgov_file f, const refgov_real *r)
{
    return fwrite(r, sizeof(refgov_real), REFGOV_OUT, f) == REFGOV_OUT;
}
static void close_file(refgov_file f) { fclose(f); }
#endif

int main(void)
{
    refgov_file in, out;
    refgov_real record[REFGOV_IN], answer[REFGOV_OUT];
    if (!open_in(&in))
        return 1;
    if (!open_out(&out)) {
        close_file(in);
        return 1;
    }
    while (read_record(in, record)) {
        int admissible = refgov_step(record, record + REFGOV_NX, record + REFGOV_NX + REFGOV_NV,
                                     answer, answer + REFGOV_NV);
        answer[REFGOV_NV + 1] = admissible ? (refgov_real)1 : (refgov_real)0;
        if (!write_record(out, answer)) {
            close_file(in);
            close_file(out);
            return 2;
        }
    }
    close_file(in);
    close_file(out);
    return 0;
}
