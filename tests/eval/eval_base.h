/* Evaluation helpers: seeded instances of the paper's settings and the two
 * baseline coverage methods of its Fig. 5 comparison. Host code, double precision, no state.
 *
 * Baselines, both run from the given positions, in place:
 *  - Euclidean k-means coverage (the paper's ref. 30 style): Lloyd's iteration on plain
 *    distances, speeds ignored (each client to the nearest robot, each robot to its cluster's
 *    mean) until no client changes cluster; the caller then scores the centers by H with the
 *    speeds (tsc_opt_cost), the clients going to whichever robot reaches them first.
 *  - Gradient descent on H over the multiplicatively weighted partition (ref. 28 style,
 *    applied to the discrete clients): the flow dp_i/dt = g_i with
 *        g_i = -dH/dp_i = sum over i's clients j of w_j (x_j - p_i) / (|x_j - p_i| lambda_i),
 *    the partition recomputed at every step. Step rule: explicit Euler steps along g scaled so
 *    that the robot with the largest |g_i| moves s metres (all robots keep the flow's relative
 *    rates, so the path is the flow's, re-timed); s starts at EVAL_GRAD_STEP0_M; a step that
 *    does not lower H is rejected and s halved; stop when s < EVAL_GRAD_STEP_MIN_M, g = 0 or
 *    after EVAL_GRAD_MAX_STEPS steps. A client sitting on its robot adds nothing to g_i (its
 *    distance has no gradient there). H decreases monotonically. */
#ifndef EVAL_BASE_H
#define EVAL_BASE_H

#include <stddef.h>
#include <stdint.h>

#include "opt/tsc_opt.h"

#define EVAL_PAPER_M 4u               /* robots of the paper's simulation and comparison */
#define EVAL_GRAD_STEP0_M 0.05
#define EVAL_GRAD_STEP_MIN_M 1e-6
#define EVAL_GRAD_MAX_STEPS 200000u
#define EVAL_GRAD_ARMIJO 0.1

/* The paper's start positions (m) and speeds (m/s), robots 1 to 4 (Section 4). */
extern const double eval_paper_x0_m[EVAL_PAPER_M];
extern const double eval_paper_y0_m[EVAL_PAPER_M];
extern const double eval_paper_speed_m_s[EVAL_PAPER_M];

/* n clients uniform in [0, size_m)^2: x then y of each client from reg_sim_uniform(&seed).
 * Deterministic for a seed. */
void eval_uniform_clients(uint64_t seed, size_t n, double size_m, double *x_m, double *y_m);

/* Lloyd's k-means from (px_m, py_m) (m centers, moved in place; an empty cluster keeps its
 * center). Returns the center updates made; stops when no client changes cluster or after
 * max_iter updates. Cost O(n m) per update. */
uint32_t eval_kmeans(const tsc_opt_clients_t *c, size_t m, double *px_m, double *py_m,
                     uint32_t max_iter);

typedef struct {
    uint32_t steps;     /* accepted steps */
    uint32_t rejected;  /* steps rejected (each halved s) */
    double H_s;         /* H at the end */
    double step_m;      /* s at the end */
} eval_grad_stats_t;

/* The gradient method above from (px_m, py_m) (robots' speeds from r; r->x_m/y_m ignored),
 * in place; assign [c->n] is work space. Cost O(n m) per step. Preconditions: as
 * tsc_opt_cost. */
eval_grad_stats_t eval_gradient(const tsc_opt_clients_t *c, const tsc_opt_robots_t *r,
                                double *px_m, double *py_m, uint32_t *assign);

#endif
