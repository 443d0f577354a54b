/*
 * render.c - the threaded local renderer. See render.h.
 */
#include "render/render.h"

#include <limits.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

int render_ncpus(void)
{
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    return n > 0 ? (int)n : 1;
}

/* ---- threaded render ----------------------------------------------------- */

/* The most render threads one image takes. */
#define RENDER_MAX_THREADS 256

typedef struct job {
    const scene_t *s;
    const accel_t *a;
    const render_settings_t *rs;
    float *rgb;
    int band_rows;
    pthread_mutex_t lock;
    pthread_cond_t progressed;
    int next_row;   /* first row not yet handed out */
    int nthreads;   /* threads started (or 1) */
    int rows_done;  /* rows finished */
    int running;    /* threads still working */
    int failed;     /* a band or the rows callback failed: no more bands */
    counters_t total; /* counters of finished bands */
    int band_y0[RENDER_MAX_THREADS]; /* first row of each thread's band in progress, INT_MAX: none */
} job_t;

/* A render thread's job and its index in job_t.band_y0. */
typedef struct worker {
    job_t *j;
    int i;
} worker_t;

/* Rows [0, return) are finished: bands are handed out top to bottom, so
 * every row above the first row not handed out and above every band in
 * progress is done. Under j->lock. */
static int rows_finished(const job_t *j, int nthreads)
{
    int y = j->next_row < j->rs->height ? j->next_row : j->rs->height;
    for (int i = 0; i < nthreads; i++)
        y = j->band_y0[i] < y ? j->band_y0[i] : y;
    return y;
}

static void *render_thread(void *arg)
{
    worker_t *wk = arg;
    job_t *j = wk->j;
    int w = j->rs->width, h = j->rs->height;
    for (;;) {
        pthread_mutex_lock(&j->lock);
        /* Bands of band_rows, shrinking near the end (to a share of what
         * is left) so that the threads finish together. */
        int y0 = j->next_row, left = h - y0;
        int rows = left / (2 * j->nthreads);
        rows = rows < 1 ? 1 : rows > j->band_rows ? j->band_rows : rows;
        int y1 = y0 + rows < h ? y0 + rows : h;
        if (j->failed)
            y0 = h;
        else
            j->next_row = y1;
        j->band_y0[wk->i] = y0 < h ? y0 : INT_MAX;
        pthread_mutex_unlock(&j->lock);
        if (y0 >= h)
            break;
        counters_t c;
        memset(&c, 0, sizeof c);
        int rc = tile_render(j->s, j->a, j->rs, y0, y1, j->rgb + (size_t)y0 * (size_t)w * 3, &c);
        pthread_mutex_lock(&j->lock);
        if (rc)
            j->failed = 1;
        counters_add(&j->total, &c);
        j->rows_done += y1 - y0;
        j->band_y0[wk->i] = INT_MAX;
        pthread_cond_signal(&j->progressed);
        pthread_mutex_unlock(&j->lock);
    }
    pthread_mutex_lock(&j->lock);
    j->running--;
    pthread_cond_signal(&j->progressed);
    pthread_mutex_unlock(&j->lock);
    return NULL;
}

int render_image(const scene_t *s, const accel_t *a, const render_settings_t *rs, int nthreads,
                 int band_rows, float *rgb, counters_t *c, render_progress_fn progress, void *ctx)
{
    return render_image_rows(s, a, rs, nthreads, band_rows, rgb, c, progress, ctx, NULL, NULL);
}

int render_image_rows(const scene_t *s, const accel_t *a, const render_settings_t *rs,
                      int nthreads, int band_rows, float *rgb, counters_t *c,
                      render_progress_fn progress, void *ctx, render_rows_fn rows, void *rows_ctx)
{
    if (nthreads < 1)
        nthreads = render_ncpus();
    if (nthreads > RENDER_MAX_THREADS)
        nthreads = RENDER_MAX_THREADS;
    if (band_rows < 1) {
        /* about 16 bands per thread, at least 1 row */
        band_rows = rs->height / (nthreads * 16);
        if (band_rows < 1)
            band_rows = 1;
    }
    job_t j;
    memset(&j, 0, sizeof j);
    j.s = s;
    j.a = a;
    j.rs = rs;
    j.rgb = rgb;
    j.band_rows = band_rows;
    j.nthreads = nthreads;
    for (int i = 0; i < RENDER_MAX_THREADS; i++)
        j.band_y0[i] = INT_MAX;
    pthread_mutex_init(&j.lock, NULL);
    pthread_cond_init(&j.progressed, NULL);

    pthread_t tids[RENDER_MAX_THREADS];
    worker_t wk[RENDER_MAX_THREADS];
    int started = 0;
    for (int i = 0; i < nthreads; i++) {
        wk[i] = (worker_t){&j, i};
        pthread_mutex_lock(&j.lock);
        j.running++;
        pthread_mutex_unlock(&j.lock);
        if (pthread_create(&tids[i], NULL, render_thread, &wk[i]) != 0) {
            pthread_mutex_lock(&j.lock);
            j.running--;
            pthread_mutex_unlock(&j.lock);
            break;
        }
        started++;
    }
    if (started == 0) { /* no threads: render on this one */
        wk[0] = (worker_t){&j, 0};
        render_thread(&wk[0]);
    }

    /* This thread waits for the bands, and hands the rows finished so far
     * to rows() as they come, while the last bands still render. */
    int sent = 0; /* rows handed to rows() */
    pthread_mutex_lock(&j.lock);
    while (j.running > 0) {
        int ready = rows && !j.failed ? rows_finished(&j, nthreads) : 0;
        if (ready > sent) {
            pthread_mutex_unlock(&j.lock);
            int rc = rows(rows_ctx, sent, ready);
            pthread_mutex_lock(&j.lock);
            if (rc)
                j.failed = 1;
            sent = ready;
        } else if (progress) {
            struct timespec ts;
            clock_gettime(CLOCK_REALTIME, &ts);
            ts.tv_nsec += 200 * 1000000L;
            if (ts.tv_nsec >= 1000000000L) {
                ts.tv_sec++;
                ts.tv_nsec -= 1000000000L;
            }
            pthread_cond_timedwait(&j.progressed, &j.lock, &ts);
            counters_t sofar = j.total;
            int done = j.rows_done;
            pthread_mutex_unlock(&j.lock);
            progress(ctx, done, rs->height, &sofar);
            pthread_mutex_lock(&j.lock);
        } else {
            pthread_cond_wait(&j.progressed, &j.lock);
        }
    }
    pthread_mutex_unlock(&j.lock);
    for (int i = 0; i < started; i++)
        pthread_join(tids[i], NULL);
    if (rows && !j.failed && sent < rs->height && rows(rows_ctx, sent, rs->height))
        j.failed = 1;
    if (progress)
        progress(ctx, j.rows_done, rs->height, &j.total);
    pthread_mutex_destroy(&j.lock);
    pthread_cond_destroy(&j.progressed);
    counters_add(c, &j.total);
    return j.failed ? -1 : 0;
}
