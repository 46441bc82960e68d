/* Lowest eigenpairs of a stack of small symmetric positive definite
 * matrices, with high relative accuracy (see eigen.c). */
#ifndef ROTPLATE_EIGEN_H
#define ROTPLATE_EIGEN_H

#ifdef __cplusplus
extern "C" {
#endif

int eigen_lowest_pairs(int G, int m, int k, const double *A, double *lam, double *V, int *flags);
int eigen_symmetric(int m, double *Z, double *d);

#ifdef __cplusplus
}
#endif

#endif
