/*
 * Test harness for an exported controller (compiled by tests/test_export_*.py with -D macros naming
 * the export: PREFIX_H, STATE, REAL, NJ, NTH, INIT, STEP, and HAS_THETA when NTH > 0).
 * stdin, one sample per line: t q[NJ] dq[NJ] q_d[NJ] dq_d[NJ] ddq_d[NJ] theta[NTH]
 * stdout, one line per sample: rc tau[NJ] theta_next[NTH]   (%.17g)
 */
#include <stdio.h>
#include PREFIX_H

int main(void)
{
    static STATE st;
    double v;
    REAL in[5 * NJ + 1], tau[NJ];
    int i, rc;
    for (;;) {
        for (i = 0; i < 5 * NJ + 1; ++i) {
            if (scanf("%lf", &v) != 1) {
                return 0;
            }
            in[i] = (REAL)v;
        }
        INIT(&st);
#ifdef HAS_THETA
        for (i = 0; i < NTH; ++i) {
            if (scanf("%lf", &v) != 1) {
                return 1;
            }
            st.theta[i] = (REAL)v;
        }
#endif
        rc = STEP(&st, in[0], in + 1, in + 1 + NJ, in + 1 + 2 * NJ, in + 1 + 3 * NJ, in + 1 + 4 * NJ, tau);
        printf("%d", rc);
        for (i = 0; i < NJ; ++i) {
            printf(" %.17g", (double)tau[i]);
        }
#ifdef HAS_THETA
        for (i = 0; i < NTH; ++i) {
            printf(" %.17g", (double)st.theta[i]);
        }
#endif
        printf("\n");
    }
}
