/* Loop driver appended to CasADi-generated code by rrrt_runtime/batch.py.
 * RRRT_FN, RRRT_N_IN, RRRT_N_OUT and RRRT_SIGNATURE (the cache key) are defined before this file
 * is included.
 * Input j of sample i starts at in[j] + i * in_stride[j] (stride 0: shared by all samples). */
#include <stdlib.h>

#define RRRT_CAT_(a, b) a##b
#define RRRT_CAT(a, b) RRRT_CAT_(a, b)

/* batch.py checks this after loading a cached library: a file under the wrong name, or a stale one,
 * must not be used. The whole string is also searched for in the file's bytes by cache_info(). */
const char *rrrt_signature(void) { return "rrrt-signature:" RRRT_SIGNATURE; }

int rrrt_batch(const double **in, const long *in_stride, double **out, const long *out_stride,
               long n, int threads) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  RRRT_CAT(RRRT_FN, _work)(&sz_arg, &sz_res, &sz_iw, &sz_w);
  int failed = 0;
#pragma omp parallel num_threads(threads) reduction(| : failed)
  {
    /* Work arrays per thread: generated functions write scratch into them. */
    const casadi_real **arg = malloc(sizeof(*arg) * (sz_arg > 0 ? sz_arg : 1));
    casadi_real **res = malloc(sizeof(*res) * (sz_res > 0 ? sz_res : 1));
    casadi_int *iw = malloc(sizeof(*iw) * (sz_iw > 0 ? sz_iw : 1));
    casadi_real *w = malloc(sizeof(*w) * (sz_w > 0 ? sz_w : 1));
    if (!arg || !res || !iw || !w) {
      failed = 1;
    } else {
#pragma omp for schedule(static)
      for (long i = 0; i < n; ++i) {
        for (int j = 0; j < RRRT_N_IN; ++j) arg[j] = in[j] + i * in_stride[j];
        for (int j = 0; j < RRRT_N_OUT; ++j) res[j] = out[j] + i * out_stride[j];
        failed |= RRRT_FN(arg, res, iw, w, 0) != 0;
      }
    }
    free(arg); free(res); free(iw); free(w);
  }
  return failed;
}

/* The samples in order, one thread: input 0 of sample i > 0 is output 0 of sample i - 1 (same size);
 * sample 0 reads in[0]. For iterations warm-started from the previous solution (Batch.scan). */
int rrrt_scan(const double **in, const long *in_stride, double **out, const long *out_stride, long n) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  RRRT_CAT(RRRT_FN, _work)(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_real **arg = malloc(sizeof(*arg) * (sz_arg > 0 ? sz_arg : 1));
  casadi_real **res = malloc(sizeof(*res) * (sz_res > 0 ? sz_res : 1));
  casadi_int *iw = malloc(sizeof(*iw) * (sz_iw > 0 ? sz_iw : 1));
  casadi_real *w = malloc(sizeof(*w) * (sz_w > 0 ? sz_w : 1));
  int failed = !arg || !res || !iw || !w;
  for (long i = 0; i < n && !failed; ++i) {
    for (int j = 0; j < RRRT_N_IN; ++j) arg[j] = in[j] + i * in_stride[j];
    if (i > 0) arg[0] = out[0] + (i - 1) * out_stride[0];
    for (int j = 0; j < RRRT_N_OUT; ++j) res[j] = out[j] + i * out_stride[j];
    failed = RRRT_FN(arg, res, iw, w, 0) != 0;
  }
  free(arg); free(res); free(iw); free(w);
  return failed;
}
