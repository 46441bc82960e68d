/* Lowest eigenpairs of a stack of small symmetric positive definite
 * matrices, with high relative accuracy, and of the spin pencil
 * A0 + gamma^2 A2 over a sweep of spins (see eigen.c). */
#ifndef ROTPLATE_EIGEN_H
#define ROTPLATE_EIGEN_H

#ifdef __cplusplus
extern "C" {
#endif

int eigen_lowest_pairs(int G, int m, int k, const double *A, double *lam, double *V, int *flags);
int eigen_symmetric(int m, double *Z, double *d);
int eigen_pencil_sweep(int G, const double *g2, int nb, const int *msz, const double *C, const double *dg,
                       const double *U, const int *rows, const int *bpar, int J, int n, int seg, int fix_signs,
                       int mode, double *lam, double *Y, int *par, int *flags, int *stats);

#ifdef __cplusplus
}
#endif

#endif
