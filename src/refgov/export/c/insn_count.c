/*
 * insn_count.c: a QEMU TCG plugin (plugin API version 1, QEMU 7.2) that counts the guest
 * instructions executed inside one address range and splits the count at every entry of one
 * function. Written for refgov's Cortex-M7 check; built with the host compiler:
 *
 *     cc -shared -fPIC -fvisibility=hidden -O2 -o libinsn_count.so insn_count.c
 *     qemu-system-arm ... -plugin ./libinsn_count.so,lo=0x...,hi=0x...,entry=0x...,out=FILE -d plugin
 *
 * lo, hi: the half-open range [lo, hi) whose instructions are counted (the governor's code);
 * entry: the address of the function whose calls delimit the records (refgov_step); out: the
 * file that receives one line per call, its instruction count. Counting is inline (an add per
 * instruction translated in the range), so counts are exact and identical from run to run.
 *
 * Debian ships QEMU without qemu-plugin.h; the few declarations below are written from the API
 * documentation of that header (opaque handles, the callback types and the functions used).
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef uint64_t qemu_plugin_id_t;
struct qemu_plugin_tb;
struct qemu_plugin_insn;
enum qemu_plugin_cb_flags { QEMU_PLUGIN_CB_NO_REGS, QEMU_PLUGIN_CB_R_REGS, QEMU_PLUGIN_CB_RW_REGS };
enum qemu_plugin_op { QEMU_PLUGIN_INLINE_ADD_U64 };
typedef void (*qemu_plugin_vcpu_tb_trans_cb_t)(qemu_plugin_id_t, struct qemu_plugin_tb *);
typedef void (*qemu_plugin_vcpu_udata_cb_t)(unsigned int, void *);
typedef void (*qemu_plugin_udata_cb_t)(qemu_plugin_id_t, void *);

void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t, qemu_plugin_vcpu_tb_trans_cb_t);
void qemu_plugin_register_vcpu_insn_exec_cb(struct qemu_plugin_insn *, qemu_plugin_vcpu_udata_cb_t,
                                            enum qemu_plugin_cb_flags, void *);
void qemu_plugin_register_vcpu_insn_exec_inline(struct qemu_plugin_insn *, enum qemu_plugin_op,
                                                void *, uint64_t);
void qemu_plugin_register_atexit_cb(qemu_plugin_id_t, qemu_plugin_udata_cb_t, void *);
size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb *);
struct qemu_plugin_insn *qemu_plugin_tb_get_insn(const struct qemu_plugin_tb *, size_t);
uint64_t qemu_plugin_insn_vaddr(const struct qemu_plugin_insn *);

#define EXPORT __attribute__((visibility("default")))
EXPORT int qemu_plugin_version = 1;

static uint64_t lo, hi, entry;
static uint64_t counter;          /* instructions executed in [lo, hi) so far */
static uint64_t *starts;          /* counter at each entry of the function */
static size_t calls, capacity;
static char out_path[4096];

static void on_entry(unsigned int vcpu, void *data)
{
    (void)vcpu; (void)data;
    if (calls == capacity) {
        capacity = capacity ? 2 * capacity : 4096;
        starts = realloc(starts, capacity * sizeof *starts);
        if (!starts) abort();
    }
    starts[calls++] = counter;
    counter += 1; /* the entry instruction itself, counted here rather than inline */
}

static void on_translate(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    size_t n = qemu_plugin_tb_n_insns(tb), i;
    (void)id;
    for (i = 0; i < n; i++) {
        struct qemu_plugin_insn *insn = qemu_plugin_tb_get_insn(tb, i);
        uint64_t pc = qemu_plugin_insn_vaddr(insn);
        if (pc == entry)
            qemu_plugin_register_vcpu_insn_exec_cb(insn, on_entry, QEMU_PLUGIN_CB_NO_REGS, NULL);
        else if (pc >= lo && pc < hi)
            qemu_plugin_register_vcpu_insn_exec_inline(insn, QEMU_PLUGIN_INLINE_ADD_U64, &counter, 1);
    }
}

static void write_counts(qemu_plugin_id_t id, void *data)
{
    FILE *out = fopen(out_path, "w");
    size_t k;
    (void)id; (void)data;
    if (!out) return;
    for (k = 0; k < calls; k++)
        fprintf(out, "%llu\n", (unsigned long long)((k + 1 < calls ? starts[k + 1] : counter) - starts[k]));
    fclose(out);
}

EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const void *info /* qemu_info_t, unused */, int argc, char **argv)
{
    int i;
    (void)info;
    for (i = 0; i < argc; i++) {
        const char *a = argv[i];
        if (!strncmp(a, "lo=", 3)) lo = strtoull(a + 3, NULL, 0);
        else if (!strncmp(a, "hi=", 3)) hi = strtoull(a + 3, NULL, 0);
        else if (!strncmp(a, "entry=", 6)) entry = strtoull(a + 6, NULL, 0) & ~(uint64_t)1;
        else if (!strncmp(a, "out=", 4)) snprintf(out_path, sizeof out_path, "%s", a + 4);
        else return -1;
    }
    if (hi <= lo || entry < lo || entry >= hi || !out_path[0]) return -1;
    qemu_plugin_register_vcpu_tb_trans_cb(id, on_translate);
    qemu_plugin_register_atexit_cb(id, write_counts, NULL);
    return 0;
}
