/* Parallel-for over the optimizer's tasks (pthreads), shared by the optimizer's translation
 * units only; not part of the API.
 *
 * tsc_opt_par_run(threads, tasks, fn, ctx) calls fn(ctx, task, worker) once for every task in
 * [0, tasks), on the calling thread and up to threads - 1 helper threads started for the call
 * and joined before it returns; worker (< threads) names the thread, so per-worker scratch can
 * be indexed by it. Tasks are handed out in increasing order to whichever thread is free, so a
 * deterministic result needs each task to write only its own outputs (the callers combine
 * them in task order afterwards). If a thread cannot be started, the rest run the tasks: the
 * results are the same. Cost: the tasks plus about 20-50 us per helper thread. */
#ifndef TSC_OPT_PAR_H
#define TSC_OPT_PAR_H

#include <stddef.h>

#define TSC_OPT_PAR_MAX_THREADS 64u

typedef void (*tsc_opt_par_fn_t)(void *ctx, size_t task, unsigned worker);

void tsc_opt_par_run(unsigned threads, size_t tasks, tsc_opt_par_fn_t fn, void *ctx);

#endif
