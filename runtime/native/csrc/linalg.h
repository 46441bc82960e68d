/* Small dense linear algebra shared by the runtime C (system.c, eigen.c). */
#ifndef ROTPLATE_LINALG_H
#define ROTPLATE_LINALG_H

#ifdef __cplusplus
extern "C" {
#endif

/* In-place Cholesky factorization A = L L^T of an SPD n x n row-major matrix
 * (L in the lower triangle).  Returns 0, or 1 + the row of the first pivot
 * that is not positive and finite. */
int cholesky_factor(int n, double *A);

/* Solve L L^T x = b in place with a factor from cholesky_factor. */
void cholesky_substitute(int n, const double *L, double *b);

/* cholesky_factor then cholesky_substitute (A overwritten; b becomes x). */
int cholesky_solve(int n, double *A, double *b);

/* Solve M x = b (M (J+1) x (J+1), hub row first) when the modal block M[1:,1:]
 * is constant with Cholesky factor L (J x J): block elimination on the hub
 * row, J^2 + O(J) operations instead of a factorization.  x0 = M[1:,1:]^-1
 * M[1:,0] and sxs = M[0,1:] x0 when the coupling is constant too (x0 = NULL:
 * computed here, M's modal rows used as scratch).  The hub pivot is the
 * effective hub inertia M00 - M[0,1:] M[1:,1:]^-1 M[1:,0]: returns 1 (row 0)
 * when it is not positive and finite, else 0; b becomes x. */
int block_solve_hub(int J, const double *L, const double *x0, double sxs, double *M, double *b);

#ifdef __cplusplus
}
#endif

#endif
