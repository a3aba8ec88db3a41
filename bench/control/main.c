/* auv-bench-control: the measuring ends of `make bench-control` (bench/control/run starts
 * the processes under test and prints the figures).
 *
 *   auv-bench-control state --lcm-url URL [--count N]
 *       publishes a WAYPOINT (source "bench") with heartbeats, then N vehicle states one at a
 *       time on STATE, each waiting for the THRUST whose state_utime is its utime: the time
 *       from publishing a state to receiving the thrust it causes (auv-propulsion must run).
 *   auv-bench-control modbus --lcm-url URL --port P [--count N]
 *       serves a Modbus TCP register map with libmodbus on 127.0.0.1:P (auv-dac must connect
 *       to it), publishes N THRUST messages one at a time and times each until the server has
 *       sent the acknowledgement of the write that carries it.
 * Both print one JSON line: {"count": N, "lost": L, "p50_us": .., "p99_us": .., "max_us": ..}.
 */
#include "clock/clock.h"

#include <auv_heartbeat_t.h>
#include <auv_thrust_t.h>
#include <auv_vehicle_state_t.h>
#include <auv_waypoint_t.h>

#include <errno.h>
#include <inttypes.h>
#include <lcm/lcm.h>
#include <modbus.h>
#include <poll.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static int cmp_i64(const void *a, const void *b)
{
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

static int report(int64_t *lat, long n, long lost)
{
    if (n == 0) {
        fprintf(stderr, "auv-bench-control: no answer at all\n");
        return 1;
    }
    qsort(lat, (size_t)n, sizeof *lat, cmp_i64);
    printf("{\"count\": %ld, \"lost\": %ld, \"p50_us\": %" PRId64 ", \"p99_us\": %" PRId64 ", \"max_us\": %" PRId64
           "}\n",
           n, lost, lat[n / 2], lat[(n * 99) / 100], lat[n - 1]);
    return 0;
}

/* ------------------------------------------------------------ state -> thrust */

typedef struct {
    int64_t want;     /* state_utime awaited */
    int64_t got_mono; /* when it came, 0 not yet */
} waiter;

static void on_thrust_for_state(const lcm_recv_buf_t *rbuf, const char *channel, const auv_thrust_t *msg,
                                void *user)
{
    (void)rbuf;
    (void)channel;
    waiter *w = user;
    if (msg->state_utime == w->want && !w->got_mono)
        w->got_mono = auv_clock_mono_us();
}

static void publish_heartbeat(lcm_t *lcm)
{
    auv_heartbeat_t hb = {.utime = auv_clock_now(), .name = (char *)"bench", .pid = getpid(), .state = 1, .status = (char *)"ok"};
    auv_heartbeat_t_publish(lcm, "HEARTBEAT", &hb);
}

static int bench_state(lcm_t *lcm, long count)
{
    waiter w = {0};
    auv_thrust_t_subscription_t *sub = auv_thrust_t_subscribe(lcm, "THRUST", on_thrust_for_state, &w);
    auv_waypoint_t wp = {.mode = AUV_WAYPOINT_T_MODE_WAYPOINT, .position = {5, 3, -1.5}, .heading = 1.57,
                         .source = (char *)"bench", .sequence = 1};
    auv_vehicle_state_t st;
    memset(&st, 0, sizeof st);
    st.position[2] = -1;
    st.depth = 1;
    st.position_valid = st.velocity_valid = st.heading_valid = st.depth_valid = 1;
    int64_t *lat = calloc((size_t)count, sizeof *lat);
    long n = 0, lost = 0, warm_answers = 0;
    int64_t last_hb = 0;
    int fd = lcm_get_fileno(lcm);
    for (long i = -200; i < count; i++) { /* the first 200 warm up */
        int64_t mono = auv_clock_mono_us();
        if (mono - last_hb > 200000) {
            publish_heartbeat(lcm);
            wp.utime = auv_clock_now();
            auv_waypoint_t_publish(lcm, "WAYPOINT", &wp);
            last_hb = mono;
        }
        /* A state moving about, so the controller's work is the real one. */
        st.utime = auv_clock_now();
        st.position[0] = 0.001 * (double)(i % 1000);
        st.heading = 0.3 + 0.0001 * (double)(i % 500);
        st.velocity[0] = 0.2;
        w.want = st.utime;
        w.got_mono = 0;
        int64_t sent = auv_clock_mono_us();
        auv_vehicle_state_t_publish(lcm, "STATE", &st);
        /* A deadline, not a timeout per poll: the timer's THRUST messages (for other
         * states) keep the socket busy and would otherwise wait forever for a lost one. */
        int64_t deadline = sent + 200000;
        while (!w.got_mono) {
            int64_t left_ms = (deadline - auv_clock_mono_us()) / 1000;
            struct pollfd pfd = {fd, POLLIN, 0};
            if (left_ms <= 0 || poll(&pfd, 1, (int)left_ms) <= 0)
                break;
            lcm_handle(lcm);
        }
        if (i < 0) {
            warm_answers += w.got_mono != 0;
            if (i == -1 && warm_answers == 0) {
                fprintf(stderr, "auv-bench-control: auv-propulsion answered none of 200 states\n");
                auv_thrust_t_unsubscribe(lcm, sub);
                free(lat);
                return 1;
            }
            continue;
        }
        if (w.got_mono)
            lat[n++] = w.got_mono - sent;
        else
            lost++;
    }
    auv_thrust_t_unsubscribe(lcm, sub);
    int rc = report(lat, n, lost);
    free(lat);
    return rc;
}

/* ------------------------------------------------------------ thrust -> Modbus ack */

typedef struct {
    int port;
    _Atomic int64_t awaited;  /* the output register value that marks the command, -1 none */
    _Atomic int64_t ack_mono; /* when its write was acknowledged */
    _Atomic int connected;
    int wake[2]; /* the server thread writes a byte here on the awaited acknowledgement */
} server;

static void *serve(void *arg)
{
    server *s = arg;
    modbus_t *ctx = modbus_new_tcp("127.0.0.1", s->port);
    modbus_mapping_t *map = modbus_mapping_new(8, 1, 8, 17);
    int listener = ctx && map ? modbus_tcp_listen(ctx, 1) : -1;
    if (listener < 0) {
        fprintf(stderr, "auv-bench-control: cannot serve on port %d: %s\n", s->port, modbus_strerror(errno));
        exit(1);
    }
    printf("listening\n");
    fflush(stdout);
    for (;;) {
        int conn = modbus_tcp_accept(ctx, &listener);
        if (conn < 0)
            continue;
        s->connected = 1;
        uint8_t req[MODBUS_TCP_MAX_ADU_LENGTH];
        for (;;) {
            int len = modbus_receive(ctx, req);
            if (len == 0)
                continue;
            if (len < 0)
                break;
            int fc = req[modbus_get_header_length(ctx)];
            if (modbus_reply(ctx, req, len, map) < 0)
                break;
            /* After the reply is sent: the write is acknowledged. */
            if (fc == MODBUS_FC_WRITE_MULTIPLE_REGISTERS && map->tab_registers[0] == s->awaited) {
                s->ack_mono = auv_clock_mono_us();
                s->awaited = -1;
                char b = 1;
                if (write(s->wake[1], &b, 1) != 1)
                    fprintf(stderr, "auv-bench-control: wake pipe: %s\n", strerror(errno));
            }
        }
        close(conn);
        s->connected = 0;
    }
    return NULL;
}

static int bench_modbus(lcm_t *lcm, long count, int port)
{
    static server s;
    s.port = port;
    s.awaited = -1;
    if (pipe(s.wake))
        return 71;
    pthread_t th;
    pthread_create(&th, NULL, serve, &s);
    for (int i = 0; i < 1000 && !s.connected; i++)
        usleep(10000);
    if (!s.connected) {
        fprintf(stderr, "auv-bench-control: auv-dac did not connect to port %d\n", port);
        return 1;
    }
    usleep(200000); /* its zeroing writes at connection pass */
    double volts[4] = {0};
    double force[4] = {0};
    int16_t channel[4] = {0, 1, 2, 3};
    int8_t sat[4] = {0};
    auv_thrust_t t = {.n = 4, .force = force, .voltage = volts, .channel = channel, .saturated = sat, .scale = 1,
                      .reason = (char *)""};
    int64_t *lat = calloc((size_t)count, sizeof *lat);
    long n = 0, lost = 0;
    for (long i = -100; i < count; i++) {
        /* Channel 0 carries a value unique among recent commands: 1 .. 4000 mV. */
        int mv = 1 + (int)((i + 100) % 4000);
        volts[0] = mv / 1000.0;
        s.ack_mono = 0;
        s.awaited = mv;
        t.utime = auv_clock_now();
        int64_t sent = auv_clock_mono_us();
        auv_thrust_t_publish(lcm, "THRUST", &t);
        struct pollfd pfd = {s.wake[0], POLLIN, 0};
        if (poll(&pfd, 1, 200) == 1) {
            char b;
            if (read(s.wake[0], &b, 1) != 1)
                break;
        }
        if (i < 0)
            continue;
        if (s.ack_mono)
            lat[n++] = s.ack_mono - sent;
        else
            lost++;
    }
    int rc = report(lat, n, lost);
    free(lat);
    return rc;
}

int main(int argc, char **argv)
{
    if (argc < 2 || (strcmp(argv[1], "state") && strcmp(argv[1], "modbus"))) {
        fprintf(stderr, "usage: auv-bench-control state|modbus --lcm-url URL [--count N] [--port P]\n");
        return 64;
    }
    long count = 10000;
    int port = 0;
    const char *url = NULL;
    for (int i = 2; i + 1 < argc; i += 2) {
        if (!strcmp(argv[i], "--count"))
            count = strtol(argv[i + 1], NULL, 10);
        else if (!strcmp(argv[i], "--lcm-url"))
            url = argv[i + 1];
        else if (!strcmp(argv[i], "--port"))
            port = (int)strtol(argv[i + 1], NULL, 10);
    }
    if (!url || count < 1 || (!strcmp(argv[1], "modbus") && port <= 0)) {
        fprintf(stderr, "auv-bench-control: --lcm-url is required (and --port for modbus)\n");
        return 64;
    }
    lcm_t *lcm = lcm_create(url);
    if (!lcm) {
        fprintf(stderr, "auv-bench-control: cannot start LCM on %s\n", url);
        return 69;
    }
    int rc = !strcmp(argv[1], "state") ? bench_state(lcm, count) : bench_modbus(lcm, count, port);
    lcm_destroy(lcm);
    return rc;
}
