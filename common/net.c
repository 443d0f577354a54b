/* net.c - thin libzmq layer. See net.h. */
#include "net.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <zmq.h>

struct net {
    void *ctx;
};

struct net_sock {
    void *z;
};

net_t *net_new(char *err, size_t errlen)
{
    net_t *n = calloc(1, sizeof *n);
    if (!n) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    n->ctx = zmq_ctx_new();
    if (!n->ctx) {
        snprintf(err, errlen, "zmq_ctx_new: %s", zmq_strerror(zmq_errno()));
        free(n);
        return NULL;
    }
    return n;
}

void net_destroy(net_t **n)
{
    if (!n || !*n)
        return;
    while (zmq_ctx_term((*n)->ctx) != 0 && zmq_errno() == EINTR)
        ;
    free(*n);
    *n = NULL;
}

static net_sock_t *sock_new(net_t *n, int type, size_t maxmsg, char *err, size_t errlen)
{
    net_sock_t *s = calloc(1, sizeof *s);
    if (!s) {
        snprintf(err, errlen, "out of memory");
        return NULL;
    }
    s->z = zmq_socket(n->ctx, type);
    if (!s->z) {
        snprintf(err, errlen, "zmq_socket: %s", zmq_strerror(zmq_errno()));
        free(s);
        return NULL;
    }
    int linger = 0, hwm = 10000;
    int64_t max = (int64_t)(maxmsg ? maxmsg : PROTO_MAX_MSG);
    zmq_setsockopt(s->z, ZMQ_LINGER, &linger, sizeof linger);
    zmq_setsockopt(s->z, ZMQ_MAXMSGSIZE, &max, sizeof max);
    zmq_setsockopt(s->z, ZMQ_SNDHWM, &hwm, sizeof hwm);
    zmq_setsockopt(s->z, ZMQ_RCVHWM, &hwm, sizeof hwm);
    return s;
}

net_sock_t *net_router_bind(net_t *n, const char *endpoint, size_t maxmsg, char *err,
                            size_t errlen)
{
    net_sock_t *s = sock_new(n, ZMQ_ROUTER, maxmsg, err, errlen);
    if (!s)
        return NULL;
    /* Unroutable replies fail instead of vanishing silently. */
    int mandatory = 1;
    zmq_setsockopt(s->z, ZMQ_ROUTER_MANDATORY, &mandatory, sizeof mandatory);
    if (zmq_bind(s->z, endpoint) != 0) {
        snprintf(err, errlen, "%s: %s", endpoint, zmq_strerror(zmq_errno()));
        net_sock_destroy(&s);
        return NULL;
    }
    return s;
}

net_sock_t *net_dealer_connect(net_t *n, const char *endpoint, size_t maxmsg, char *err,
                               size_t errlen)
{
    net_sock_t *s = sock_new(n, ZMQ_DEALER, maxmsg, err, errlen);
    if (!s)
        return NULL;
    if (zmq_connect(s->z, endpoint) != 0) {
        snprintf(err, errlen, "%s: %s", endpoint, zmq_strerror(zmq_errno()));
        net_sock_destroy(&s);
        return NULL;
    }
    return s;
}

void net_sock_destroy(net_sock_t **s)
{
    if (!s || !*s)
        return;
    zmq_close((*s)->z);
    free(*s);
    *s = NULL;
}

int net_endpoint(net_sock_t *s, char *buf, size_t buflen)
{
    size_t len = buflen;
    if (zmq_getsockopt(s->z, ZMQ_LAST_ENDPOINT, buf, &len) != 0)
        return -1;
    if (len == 0 || len > buflen)
        return -1;
    buf[len - 1] = 0;
    return 0;
}

int net_send(net_sock_t *s, const frames_t *fr)
{
    for (int i = 0; i < fr->n; i++) {
        int flags = ZMQ_DONTWAIT | (i + 1 < fr->n ? ZMQ_SNDMORE : 0);
        int rc;
        do {
            rc = zmq_send(s->z, fr->f[i].data ? fr->f[i].data : (const void *)"", fr->f[i].len,
                          flags);
        } while (rc < 0 && zmq_errno() == EINTR);
        if (rc < 0)
            return -1; /* on the first frame nothing was queued; later frames cannot fail */
    }
    return 0;
}

int net_recv(net_sock_t *s, frames_t *fr, bool wait)
{
    frames_init(fr);
    bool too_many = false;
    for (;;) {
        zmq_msg_t msg;
        zmq_msg_init(&msg);
        int rc = zmq_msg_recv(&msg, s->z, wait || fr->n > 0 || too_many ? 0 : ZMQ_DONTWAIT);
        if (rc < 0) {
            int e = zmq_errno();
            zmq_msg_close(&msg);
            if (e == EAGAIN && fr->n == 0 && !too_many)
                return 1;
            if (e == EINTR && fr->n == 0 && !too_many)
                return 1;
            if (e == EINTR)
                continue; /* mid-message: the rest is already queued */
            frames_release(fr);
            return -1;
        }
        int more = zmq_msg_more(&msg);
        if (!too_many) {
            if (frames_add(fr, zmq_msg_data(&msg), zmq_msg_size(&msg)) < 0) {
                too_many = true;
                frames_release(fr);
            }
        }
        zmq_msg_close(&msg);
        if (!more)
            break;
    }
    if (too_many) {
        frames_release(fr);
        return -2;
    }
    return 0;
}

int net_poll(net_pollitem_t *items, int n, long timeout_ms)
{
    zmq_pollitem_t zi[16];
    if (n < 0 || n > 16)
        return -1;
    for (int i = 0; i < n; i++) {
        zi[i].socket = items[i].sock ? items[i].sock->z : NULL;
        zi[i].fd = items[i].sock ? 0 : items[i].fd;
        zi[i].events = ZMQ_POLLIN;
        zi[i].revents = 0;
        items[i].readable = false;
    }
    int rc = zmq_poll(zi, n, timeout_ms);
    if (rc < 0)
        return zmq_errno() == EINTR ? 0 : -1;
    for (int i = 0; i < n; i++)
        items[i].readable = (zi[i].revents & ZMQ_POLLIN) != 0;
    return rc;
}

const char *net_version(void)
{
    static char buf[32];
    int a, b, c;
    zmq_version(&a, &b, &c);
    snprintf(buf, sizeof buf, "%d.%d.%d", a, b, c);
    return buf;
}
