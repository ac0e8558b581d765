/* Factorise a Matrix Market stiffness matrix exported by `cuffsim compliance --export-matrix`
 * with CHOLMOD (supernodal), under METIS or AMD ordering, solve six right-hand sides with it
 * (the six footprints of the phantom), and print the figures to compare with faer's in
 * mesh.json. Not part of the build or the tests: a measuring tool.
 *
 * Build and run (Debian: apt-get install libsuitesparse-dev):
 *   cc -O2 -I/usr/include/suitesparse benches/cholmod/compare.c -lcholmod -lsuitesparseconfig -o /tmp/cholmod-compare
 *   /tmp/cholmod-compare K.mtx metis     (or amd)
 */
#include <cholmod.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(int argc, char **argv) {
    if (argc < 3) {
        fprintf(stderr, "usage: %s K.mtx metis|amd\n", argv[0]);
        return 2;
    }
    cholmod_common c;
    cholmod_start(&c);
    FILE *f = fopen(argv[1], "r");
    if (!f) {
        perror(argv[1]);
        return 2;
    }
    cholmod_sparse *a = cholmod_read_sparse(f, &c);
    fclose(f);
    if (!a) {
        fprintf(stderr, "cannot read %s\n", argv[1]);
        return 2;
    }
    c.nmethods = 1;
    c.method[0].ordering = strcmp(argv[2], "amd") == 0 ? CHOLMOD_AMD : CHOLMOD_METIS;
    c.postorder = 1;
    c.supernodal = CHOLMOD_SUPERNODAL;
    double t0 = now();
    cholmod_factor *l = cholmod_analyze(a, &c);
    double t1 = now();
    cholmod_factorize(a, l, &c);
    double t2 = now();
    if (c.status != CHOLMOD_OK) {
        fprintf(stderr, "factorisation failed: status %d\n", c.status);
        return 1;
    }
    /* Six right-hand sides at once, as cuffsim solves the six footprints. */
    cholmod_dense *b = cholmod_ones(a->nrow, 6, CHOLMOD_REAL, &c);
    double t3 = now();
    cholmod_dense *x = cholmod_solve(CHOLMOD_A, l, b, &c);
    double t4 = now();
    if (!x) {
        fprintf(stderr, "solve failed: status %d\n", c.status);
        return 1;
    }
    cholmod_free_dense(&x, &c);
    cholmod_free_dense(&b, &c);
    /* nnz(L) is the exact count of the factor's nonzeros; a supernodal factor stores more
     * (the zeros its relaxed amalgamation adds): xsize values. faer's mesh.json reports the
     * stored values, so xsize is the figure to compare with. */
    printf("n %zu, nnz(A) %zu, ordering %s: analyze %.3f s, numeric %.3f s, six solves %.3f s, nnz(L) %.0f, stored values (xsize) %zu, flops %.3g\n",
           (size_t)a->nrow, (size_t)cholmod_nnz(a, &c), argv[2], t1 - t0, t2 - t1, t4 - t3,
           c.lnz, (size_t)l->xsize, c.fl);
    cholmod_free_factor(&l, &c);
    cholmod_free_sparse(&a, &c);
    cholmod_finish(&c);
    return 0;
}
