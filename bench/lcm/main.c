/* auv-bench-lcm: LCM's own round-trip latency on this machine.
 *
 * The parent publishes a vehicle_state_t on BENCH_PING; a second process (this
 * program with --echo) republishes each one on BENCH_PONG; the parent times the
 * round trip with the monotonic clock. One message is in flight at a time, so the
 * figure is the latency of the bus, not its throughput. It is the floor that every
 * later latency figure of the project (control, vision) is compared with.
 */
#include "clock/clock.h"

#include <auv_vehicle_state_t.h>
#include <inttypes.h>
#include <lcm/lcm.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

typedef struct {
    int64_t sent_mono;
    int64_t got;
    int64_t expect_seq;
    int64_t rtt_us;
} pinger;

static void on_bench_pong(const lcm_recv_buf_t *rbuf, const char *channel, const auv_vehicle_state_t *msg,
                          void *user)
{
    (void)rbuf;
    (void)channel;
    pinger *pg = user;
    if (msg->dvl_utime != pg->expect_seq) return; /* a late echo of an earlier, timed-out ping */
    pg->rtt_us = auv_clock_mono_us() - pg->sent_mono;
    pg->got = 1;
}

static void on_bench_ping(const lcm_recv_buf_t *rbuf, const char *channel, const auv_vehicle_state_t *msg,
                          void *user)
{
    (void)rbuf;
    (void)channel;
    auv_vehicle_state_t_publish(user, "BENCH_PONG", msg);
}

static int cmp_i64(const void *a, const void *b)
{
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

static int echo(const char *url)
{
    lcm_t *lcm = lcm_create(url);
    if (!lcm) {
        fprintf(stderr, "auv-bench-lcm: echo: cannot start LCM on %s\n", url);
        return 69;
    }
    auv_vehicle_state_t_subscribe(lcm, "BENCH_PING", on_bench_ping, lcm);
    /* Exits when the parent goes away (stdin closes) */
    struct pollfd pfd[2] = {{lcm_get_fileno(lcm), POLLIN, 0}, {0, POLLIN, 0}};
    for (;;) {
        if (poll(pfd, 2, 1000) < 0) continue;
        if (pfd[0].revents & POLLIN) lcm_handle(lcm);
        if (pfd[1].revents) break;
    }
    lcm_destroy(lcm);
    return 0;
}

int main(int argc, char **argv)
{
    long count = 10000;
    char url[128];
    bool json = false;
    snprintf(url, sizeof url, "udpm://239.255.76.67:%d?ttl=0", 20000 + (int)(getpid() % 20000));
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--count") && i + 1 < argc) count = strtol(argv[++i], NULL, 10);
        else if (!strcmp(argv[i], "--lcm-url") && i + 1 < argc) snprintf(url, sizeof url, "%s", argv[++i]);
        else if (!strcmp(argv[i], "--echo") && i + 1 < argc) return echo(argv[i + 1]);
        else if (!strcmp(argv[i], "--json")) json = true;
        else {
            fprintf(stderr, "usage: auv-bench-lcm [--count N] [--lcm-url URL] [--json]\n"
                            "  round-trip latency of LCM through a second (echo) process\n");
            return !strcmp(argv[i], "--help") ? 0 : 64;
        }
    }
    if (count < 10) count = 10;

    int to_child[2];
    if (pipe(to_child)) return 71;
    pid_t child = fork();
    if (child == 0) {
        dup2(to_child[0], 0);
        close(to_child[1]);
        execl("/proc/self/exe", argv[0], "--echo", url, (char *)NULL);
        _exit(127);
    }
    close(to_child[0]);

    lcm_t *lcm = lcm_create(url);
    if (!lcm) {
        fprintf(stderr, "auv-bench-lcm: cannot start LCM on %s\n", url);
        return 69;
    }
    pinger pg = {0};
    auv_vehicle_state_t_subscribe(lcm, "BENCH_PONG", on_bench_pong, &pg);
    int64_t *rtt = calloc((size_t)count, sizeof *rtt);
    auv_vehicle_state_t msg;
    memset(&msg, 0, sizeof msg);
    long lost = 0, n = 0;
    int fd = lcm_get_fileno(lcm);

    /* Warm-up: wait until the echo process answers. */
    for (int tries = 0; tries < 200; tries++) {
        pg.got = 0;
        pg.expect_seq = msg.dvl_utime = -1 - tries;
        pg.sent_mono = auv_clock_mono_us();
        auv_vehicle_state_t_publish(lcm, "BENCH_PING", &msg);
        if (lcm_handle_timeout(lcm, 50) > 0 && pg.got) break;
    }
    for (long i = 0; i < count + 200; i++) {
        pg.got = 0;
        pg.expect_seq = msg.dvl_utime = i;
        msg.utime = auv_clock_now();
        pg.sent_mono = auv_clock_mono_us();
        auv_vehicle_state_t_publish(lcm, "BENCH_PING", &msg);
        while (!pg.got) {
            struct pollfd pfd = {fd, POLLIN, 0};
            if (poll(&pfd, 1, 200) <= 0) break;
            lcm_handle(lcm);
        }
        if (i < 200) continue; /* further warm-up, not counted */
        if (pg.got) rtt[n++] = pg.rtt_us;
        else lost++;
    }
    close(to_child[1]);
    kill(child, SIGTERM);
    waitpid(child, NULL, 0);
    lcm_destroy(lcm);
    if (n == 0) {
        fprintf(stderr, "auv-bench-lcm: no echo came back (is the multicast route there? make deps)\n");
        return 1;
    }
    qsort(rtt, (size_t)n, sizeof *rtt, cmp_i64);
    int64_t p50 = rtt[n / 2], p99 = rtt[(n * 99) / 100], mx = rtt[n - 1];
    if (json)
        printf("{\"messages\": %ld, \"lost\": %ld, \"bytes\": %d, \"p50_us\": %" PRId64 ", \"p99_us\": %" PRId64
               ", \"max_us\": %" PRId64 "}\n",
               n, lost, auv_vehicle_state_t_encoded_size(&msg), p50, p99, mx);
    else
        printf("LCM round trip (publish, echo by a second process, receive), %ld messages of %d bytes, %ld lost:\n"
               "  p50 %" PRId64 " us   p99 %" PRId64 " us   max %" PRId64 " us\n",
               n, auv_vehicle_state_t_encoded_size(&msg), lost, p50, p99, mx);
    free(rtt);
    return 0;
}
