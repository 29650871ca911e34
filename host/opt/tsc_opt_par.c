/* Parallel-for (see tsc_opt_par.h): a mutex-guarded task counter, helpers joined at the end. */
#include "opt/tsc_opt_par.h"

#include <pthread.h>

typedef struct {
    pthread_mutex_t lock;
    size_t next;
    size_t tasks;
    tsc_opt_par_fn_t fn;
    void *ctx;
} shared_t;

typedef struct {
    shared_t *s;
    unsigned worker;
} helper_t;

static void drain(shared_t *s, unsigned worker)
{
    for (;;) {
        (void)pthread_mutex_lock(&s->lock);
        const size_t task = s->next < s->tasks ? s->next++ : s->tasks;
        (void)pthread_mutex_unlock(&s->lock);
        if (task == s->tasks) {
            return;
        }
        s->fn(s->ctx, task, worker);
    }
}

static void *helper_main(void *arg)
{
    const helper_t *h = arg;
    drain(h->s, h->worker);
    return NULL;
}

void tsc_opt_par_run(unsigned threads, size_t tasks, tsc_opt_par_fn_t fn, void *ctx)
{
    if (threads > TSC_OPT_PAR_MAX_THREADS) {
        threads = TSC_OPT_PAR_MAX_THREADS;
    }
    if (threads > tasks) {
        threads = (unsigned)tasks;
    }
    if (threads <= 1u) {
        for (size_t t = 0; t < tasks; t++) {
            fn(ctx, t, 0u);
        }
        return;
    }
    shared_t s = {PTHREAD_MUTEX_INITIALIZER, 0u, tasks, fn, ctx};
    pthread_t tid[TSC_OPT_PAR_MAX_THREADS];
    helper_t h[TSC_OPT_PAR_MAX_THREADS];
    unsigned started = 0;
    for (unsigned k = 1; k < threads; k++) {
        h[started] = (helper_t){&s, started + 1u};
        if (pthread_create(&tid[started], NULL, helper_main, &h[started]) == 0) {
            started++;
        }
    }
    drain(&s, 0u);
    for (unsigned k = 0; k < started; k++) {
        (void)pthread_join(tid[k], NULL);
    }
    (void)pthread_mutex_destroy(&s.lock);
}
