/* nonfinite_driver.c: refgov_step and refgov_is_admissible on non-finite and extreme inputs.
 *
 * Built with -fsanitize=address,undefined by tests/export/test_c_backend.py; argv[1] is the
 * export's decay factor. Every input slot in turn holds NaN, +inf, -inf or a huge finite value;
 * the step must return 0 with kappa = 0 and v = beta v_prev (0 in a non-finite component)
 * for the non-finite ones, and must not call a huge state admissible. Prints "checked N".
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "refgov_governor.h"

#define SLOTS (REFGOV_NX + 2 * REFGOV_NV)

static int failures = 0;

static void fail(const char *what, int slot, double value)
{
    printf("FAIL %s (slot %d = %g)\n", what, slot, value);
    ++failures;
}

int main(int argc, char **argv)
{
    const double special[] = {NAN, INFINITY, -INFINITY, 1e30, -1e30, 3.0e38};
    const double decay = argc > 1 ? atof(argv[1]) : 0.98;
    refgov_real base[SLOTS] = {0.3, 0.05, -0.1, 0.2, -0.02, 0.1, 0.4, -0.3, 1.0, -0.5};
    unsigned checked = 0;
    int slot, k, s;
    for (slot = 0; slot < SLOTS; ++slot) {
        for (k = 0; k < (int)(sizeof special / sizeof special[0]); ++k) {
            refgov_real in[SLOTS], v[REFGOV_NV] = {12345, 12345}, kappa = 12345;
            int finite_value, ok;
            for (s = 0; s < SLOTS; ++s)
                in[s] = base[s];
            in[slot] = (refgov_real)special[k];
            finite_value = isfinite((double)in[slot]) != 0;
            ok = refgov_step(in, in + REFGOV_NX, in + REFGOV_NX + REFGOV_NV, v, &kappa);
            ++checked;
            if (!finite_value) {
                if (ok != 0 || kappa != 0)
                    fail("non-finite input accepted", slot, special[k]);
                for (s = 0; s < REFGOV_NV; ++s) {
                    refgov_real expected = slot == REFGOV_NX + s ? 0 : (refgov_real)decay * in[REFGOV_NX + s];
                    if (!(fabs((double)(v[s] - expected)) <= 1e-6 * (1.0 + fabs((double)expected))))
                        fail("fallback reference", slot, special[k]);
                }
            } else if (slot < REFGOV_NX && ok) {
                fail("a huge state called admissible", slot, special[k]);
            }
            if (!finite_value && refgov_is_admissible(in, in + REFGOV_NX))
                if (slot < REFGOV_NX + REFGOV_NV)
                    fail("refgov_is_admissible on a non-finite pair", slot, special[k]);
            if (!(kappa >= 0 && kappa <= 1))
                fail("kappa outside [0, 1]", slot, special[k]);
        }
    }
    /* ordinary inputs through every path (exercised under the sanitizers too) */
    for (k = 0; k < 2000; ++k) {
        refgov_real in[SLOTS], v[REFGOV_NV], kappa;
        for (s = 0; s < SLOTS; ++s)
            in[s] = base[s] * (refgov_real)(((k * 7919 + s * 104729) % 2001) / 500.0 - 2.0);
        refgov_step(in, in + REFGOV_NX, in + REFGOV_NX + REFGOV_NV, v, &kappa);
        refgov_is_admissible(in, in + REFGOV_NX);
        ++checked;
        if (!(kappa >= 0 && kappa <= 1))
            fail("kappa outside [0, 1]", -1, (double)k);
    }
    printf("checked %u\n", checked);
    return failures != 0;
}
