/* IPOPT's callbacks for the design kernel's smaller NLP (design_kernel.py), in C: one call of
 * IpoptSolve runs every iteration without Python. The design kernel (a batch library's rrrt_batch)
 * gives y, its Jacobian and Hessian in the design x at every sample; this file sums what IPOPT
 * asks for from them. Declarations are IPOPT 3.14's C interface (IpStdCInterface.h; Index int). */
#include <stdbool.h>
#include <string.h>
#include <time.h>

typedef int (*rrrt_kernel)(const double **in, const long *in_stride, double **out, const long *out_stride,
                           long n, int threads);

/* design_kernel.py reads its ctypes mirror from this definition (compute/cstruct.py), and checks its
 * size against rrrt_design_size() where the library is built. */
typedef struct {
    rrrt_kernel kernel;
    const double **inputs;      /* p, pd, pdd (N x 3) and the design (inputs[3] == x_in) */
    const long *in_stride;
    double **outputs;           /* y (N x m), jac (N x m x n), hess (N x m x pairs): per sample column-major */
    const long *out_stride;
    long N;
    int threads, n, m, pairs, pieces;
    double *x_in;               /* the design the outputs are for */
    int have;                   /* whether they are */
    int kernel_failed;
    int chosen_valid;           /* whether `chosen` is for x_in and the terms below */
    /* terms entering as their largest piece: sample, the rows of its pieces, weight */
    long nf;
    const long *f_k, *f_rows;
    const double *fw;
    long *chosen, *last_chosen, *flips;
    long flip_limit;
    /* constraints g <= 0 (sample, row) */
    long nc;
    const long *c_k, *c_r;
    /* epigraph rows piece - s <= 0 (sample, row, slack) and the slacks' weights */
    long ne;
    const long *e_k, *e_r, *e_s;
    long ns;
    const double *sw;
    double deadline;            /* CLOCK_MONOTONIC seconds */
    int stop;                   /* 1: a term's piece kept changing (a kink), 2: the deadline */
    int iterations;
    double objective;           /* at that iteration: design_kernel's progress display reads both */
} rrrt_design;

#define Y(o, k, r) ((o)->outputs[0][(k) * (o)->m + (r)])
#define JAC(o, k, r, j) ((o)->outputs[1][((k) * (o)->n + (j)) * (o)->m + (r)])

/* sum_i w_i out(k_i, r_i, column) over `count` rows (sample k, row r) of an output with `columns`
 * columns per sample: y (1), jac (n) or hess (pairs). */
static double weighted(const rrrt_design *o, const double *w, const long *k, const long *r, long count,
                       const double *out, long columns, long column) {
    double sum = 0;
    for (long i = 0; i < count; i++)
        sum += w[i] * out[(k[i] * columns + column) * o->m + r[i]];
    return sum;
}

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

/* The kernel's outputs at x (kept for the last x): 0, or nonzero where the kernel failed. */
int rrrt_at(rrrt_design *o, const double *x) {
    if (!o->have || memcmp(o->x_in, x, sizeof(double) * o->n)) {
        memcpy(o->x_in, x, sizeof(double) * o->n);
        o->have = 1, o->chosen_valid = 0;
        o->kernel_failed = o->kernel(o->inputs, o->in_stride, o->outputs, o->out_stride, o->N, o->threads) != 0;
    }
    return o->kernel_failed;
}

/* The kernel's outputs at x, and the entering terms' largest pieces there. */
static bool at(rrrt_design *o, const double *x) {
    if (rrrt_at(o, x))
        return false;
    if (!o->chosen_valid) {
        for (long i = 0; i < o->nf; i++) {
            const long *rows = o->f_rows + i * o->pieces;
            long best = rows[0];
            for (int p = 1; p < o->pieces; p++)
                if (Y(o, o->f_k[i], rows[p]) > Y(o, o->f_k[i], best))
                    best = rows[p];
            o->chosen[i] = best;
        }
        o->chosen_valid = 1;
    }
    return true;
}

bool rrrt_eval_f(int n, double *x, bool new_x, double *obj, void *data) {
    rrrt_design *o = data;
    if (!at(o, x))
        return false;
    double f = weighted(o, o->fw, o->f_k, o->chosen, o->nf, o->outputs[0], 1, 0);
    for (long s = 0; s < o->ns; s++)
        f += o->sw[s] * x[o->n + s];
    *obj = f;
    return true;
}

bool rrrt_eval_grad_f(int n, double *x, bool new_x, double *grad, void *data) {
    rrrt_design *o = data;
    if (!at(o, x))
        return false;
    for (int j = 0; j < o->n; j++)
        grad[j] = weighted(o, o->fw, o->f_k, o->chosen, o->nf, o->outputs[1], o->n, j);
    for (long s = 0; s < o->ns; s++)
        grad[o->n + s] = o->sw[s];
    return true;
}

bool rrrt_eval_g(int n, double *x, bool new_x, int m, double *g, void *data) {
    rrrt_design *o = data;
    if (!at(o, x))
        return false;
    for (long i = 0; i < o->nc; i++)
        g[i] = Y(o, o->c_k[i], o->c_r[i]);
    for (long e = 0; e < o->ne; e++)
        g[o->nc + e] = Y(o, o->e_k[e], o->e_r[e]) - x[o->n + o->e_s[e]];
    return true;
}

/* Rows dense in the design, and each epigraph row's entry for its slack after them. */
bool rrrt_eval_jac_g(int n, double *x, bool new_x, int m, int nele, int *row, int *col, double *values,
                     void *data) {
    rrrt_design *o = data;
    long k = 0;
    if (!values) {
        for (long i = 0; i < o->nc + o->ne; i++)
            for (int j = 0; j < o->n; j++, k++)
                row[k] = (int)i, col[k] = j;
        for (long e = 0; e < o->ne; e++, k++)
            row[k] = (int)(o->nc + e), col[k] = (int)(o->n + o->e_s[e]);
        return true;
    }
    if (!at(o, x))
        return false;
    for (long i = 0; i < o->nc; i++)
        for (int j = 0; j < o->n; j++)
            values[k++] = JAC(o, o->c_k[i], o->c_r[i], j);
    for (long e = 0; e < o->ne; e++)
        for (int j = 0; j < o->n; j++)
            values[k++] = JAC(o, o->e_k[e], o->e_r[e], j);
    for (long e = 0; e < o->ne; e++)
        values[k++] = -1.0;
    return true;
}

/* The design block's lower triangle, pair q = (i, j >= i) as row j, column i (the kernel's order). */
bool rrrt_eval_h(int n, double *x, bool new_x, double obj_factor, int m, double *lambda, bool new_lambda,
                 int nele, int *row, int *col, double *values, void *data) {
    rrrt_design *o = data;
    if (!values) {
        int q = 0;
        for (int i = 0; i < o->n; i++)
            for (int j = i; j < o->n; j++, q++)
                row[q] = j, col[q] = i;
        return true;
    }
    if (!at(o, x))
        return false;
    for (int q = 0; q < o->pairs; q++)
        values[q] = obj_factor * weighted(o, o->fw, o->f_k, o->chosen, o->nf, o->outputs[2], o->pairs, q)
                    + weighted(o, lambda, o->c_k, o->c_r, o->nc, o->outputs[2], o->pairs, q)
                    + weighted(o, lambda + o->nc, o->e_k, o->e_r, o->ne, o->outputs[2], o->pairs, q);
    return true;
}

/* Once per iteration, at the accepted point (the last evaluated): count the terms whose largest
 * piece changed; stop past the deadline or once one has changed flip_limit times. */
bool rrrt_intermediate(int mode, int iteration, double obj, double inf_pr, double inf_du, double mu, double d_norm,
                       double regularization, double alpha_du, double alpha_pr, int ls_trials, void *data) {
    rrrt_design *o = data;
    o->iterations = iteration;
    o->objective = obj;
    long most = 0;
    for (long i = 0; i < o->nf; i++) {
        if (iteration > 0 && o->chosen[i] != o->last_chosen[i])
            o->flips[i]++;
        o->last_chosen[i] = o->chosen[i];
        if (o->flips[i] > most)
            most = o->flips[i];
    }
    if (now() > o->deadline)
        o->stop = 2;
    else if (most >= o->flip_limit)
        o->stop = 1;
    return !o->stop;
}

/* The deadline `seconds` from now (the caller's clock need not be CLOCK_MONOTONIC). */
/* The struct's size as this compiler lays it out, against the ctypes mirror's. */
long rrrt_design_size(void) {
    return sizeof(rrrt_design);
}

void rrrt_set_deadline(rrrt_design *o, double seconds) {
    o->deadline = now() + seconds;
}
