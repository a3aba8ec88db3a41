#include "dac_server.h"

#include <errno.h>
#include <math.h>
#include <netinet/in.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <time.h>
#include <unistd.h>

#include "log/log.h"

int sim_dac_init(sim_dac *d, const auv_config *cfg, uint32_t seed, int previous_port, char *err, size_t errlen)
{
    memset(d, 0, sizeof *d);
    d->listen_fd = -1;
    for (int i = 0; i < SIM_DAC_MAX_CLIENTS; i++) d->clients[i] = -1;
    if (auv_dac_map_load(&d->layout, cfg, err, errlen)) return -1;
    const auv_dac_map *m = &d->layout;
    auv_config_reader s;
    auv_config_reader_init(&s, cfg);
    d->port = (int)auv_config_read_real_in(&s, "sim.modbus_port", 0, 0, 65535);
    d->pressure_channel = (int)auv_config_read_real_in(&s, "depth.channel", 13, 0, m->n_inputs - 1);
    d->depth_a = auv_config_read_real(&s, "depth.a", 0.4);
    d->depth_b = auv_config_read_real(&s, "depth.b", 5.0);
    if (!(fabs(d->depth_b) > 1e-9)) auv_config_reader_fail(&s, "depth.b", "0: no voltage gives a depth");
    d->pressure_noise = auv_config_read_real_in(&s, "sim.pressure_noise", 0.001, 0, 1);
    d->supply_voltage = auv_config_read_real_in(&s, "sim.supply_voltage", auv_config_read_real(&s, "propulsion.supply_voltage", 33), 0, 600);
    d->supply_noise = auv_config_read_real_in(&s, "sim.supply_noise", 0.05, 0, 10);
    d->dropper_output = (int)auv_config_read_real_in(&s, "dropper.output", 0, 0, m->n_coils - 1);
    d->kill_at = auv_config_read_real(&s, "sim.kill_at", -1);
    d->kill_release_at = auv_config_read_real(&s, "sim.kill_release_at", -1);
    d->mission_switch_at = auv_config_read_real(&s, "sim.mission_switch_at", 0);
    d->leak_at = auv_config_read_real(&s, "sim.leak_at", -1);
    d->battery_start = auv_config_read_real_in(&s, "sim.battery_start", d->supply_voltage, 0, 600);
    d->battery_drain = auv_config_read_real_in(&s, "sim.battery_drain", 0, 0, 100);
    if (auv_config_reader_status(&s, err, errlen)) return -1;
    if (auv_safety_load(&d->safety, cfg, m->n_discrete, m->n_inputs, err, errlen)) return -1;

    /* A simulator restarted in the same run takes its predecessor's port back when it can,
     * so the dac process reconnects to it without a new configuration. */
    bool fallback = d->port == 0 && previous_port > 0;
    if (fallback) d->port = previous_port;
    d->ctx = modbus_new_tcp("127.0.0.1", d->port);
    int last_input = m->ai_register + m->n_inputs;
    if (m->supply_register + 1 > last_input) last_input = m->supply_register + 1;
    d->map = modbus_mapping_new(m->n_coils, m->di_register + m->n_discrete, m->ao_register + m->n_outputs, last_input);
    if (!d->ctx || !d->map) {
        snprintf(err, errlen, "modbus: cannot allocate the server: %s", modbus_strerror(errno));
        return -1;
    }
    /* A client that sends half a request must not hold the simulation up. */
    modbus_set_indication_timeout(d->ctx, 0, 100000);
    d->listen_fd = modbus_tcp_listen(d->ctx, SIM_DAC_MAX_CLIENTS);
    if (d->listen_fd < 0 && fallback) {
        auv_info("modbus: port %d of the previous run is taken: picking a free one", d->port);
        modbus_free(d->ctx);
        d->port = 0;
        d->ctx = modbus_new_tcp("127.0.0.1", 0);
        if (d->ctx) modbus_set_indication_timeout(d->ctx, 0, 100000);
        d->listen_fd = d->ctx ? modbus_tcp_listen(d->ctx, SIM_DAC_MAX_CLIENTS) : -1;
    }
    if (d->listen_fd < 0) {
        snprintf(err, errlen, "modbus: cannot listen on 127.0.0.1:%d: %s", d->port, modbus_strerror(errno));
        return -1;
    }
    struct sockaddr_in a;
    socklen_t len = sizeof a;
    if (getsockname(d->listen_fd, (struct sockaddr *)&a, &len) == 0) d->port = ntohs(a.sin_port);
    snprintf(d->address, sizeof d->address, "tcp://127.0.0.1:%d", d->port);
    d->noise = sim_noise_new(seed, "dac");
    return 0;
}

void sim_dac_free(sim_dac *d)
{
    for (int i = 0; i < SIM_DAC_MAX_CLIENTS; i++)
        if (d->clients[i] >= 0) close(d->clients[i]);
    if (d->listen_fd >= 0) close(d->listen_fd);
    if (d->map) modbus_mapping_free(d->map);
    if (d->ctx) modbus_free(d->ctx);
    sim_noise_free(d->noise);
    memset(d, 0, sizeof *d);
    d->listen_fd = -1;
}

int sim_dac_accept(sim_dac *d)
{
    int fd = accept(d->listen_fd, NULL, NULL);
    if (fd < 0) return -1;
    /* The kernel stamps what arrives (sim_dac_arrival_wall_us). */
    int on = 1;
    if (setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on) < 0)
        auv_warn(d->address, "no receive timestamps (%s): writes take effect when read", strerror(errno));
    for (int i = 0; i < SIM_DAC_MAX_CLIENTS; i++)
        if (d->clients[i] < 0) {
            d->clients[i] = fd;
            return fd;
        }
    auv_warn(d->address, "more than %d Modbus clients: connection refused", SIM_DAC_MAX_CLIENTS);
    close(fd);
    return -1;
}

void sim_dac_drop(sim_dac *d, int fd)
{
    for (int i = 0; i < SIM_DAC_MAX_CLIENTS; i++)
        if (d->clients[i] == fd) d->clients[i] = -1;
    close(fd);
}

int64_t sim_dac_arrival_wall_us(int fd)
{
    char byte;
    struct iovec iov = {&byte, 1};
    union {
        char buf[CMSG_SPACE(sizeof(struct timespec))];
        struct cmsghdr align;
    } control;
    struct msghdr msg = {.msg_iov = &iov, .msg_iovlen = 1, .msg_control = control.buf,
                         .msg_controllen = sizeof control.buf};
    if (recvmsg(fd, &msg, MSG_PEEK | MSG_DONTWAIT) <= 0) return -1;
    for (struct cmsghdr *c = CMSG_FIRSTHDR(&msg); c; c = CMSG_NXTHDR(&msg, c))
        if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_TIMESTAMPNS) {
            struct timespec ts;
            memcpy(&ts, CMSG_DATA(c), sizeof ts);
            return (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
        }
    return -1;
}

int sim_dac_serve(sim_dac *d, int fd)
{
    uint8_t query[MODBUS_TCP_MAX_ADU_LENGTH];
    modbus_set_socket(d->ctx, fd);
    int rc = modbus_receive(d->ctx, query);
    if (rc == 0) return 0; /* addressed to another unit */
    if (rc < 0) {
        if (errno != ECONNRESET && errno != EBADF && errno != ETIMEDOUT && errno != EPIPE && errno != 0)
            auv_warn(d->address, "Modbus client dropped: %s", modbus_strerror(errno));
        sim_dac_drop(d, fd);
        return -1;
    }
    d->requests++;
    int offset = modbus_get_header_length(d->ctx);
    uint8_t function = query[offset];
    if (modbus_reply(d->ctx, query, rc, d->map) < 0) {
        d->bad_requests++;
        sim_dac_drop(d, fd);
        return -1;
    }
    switch (function) {
    case 0x05: case 0x06: case 0x0f: case 0x10: case 0x16: case 0x17: return 1;
    default: return 0;
    }
}

void sim_dac_stop(sim_dac *d)
{
    for (int i = 0; i < SIM_DAC_MAX_CLIENTS; i++)
        if (d->clients[i] >= 0) sim_dac_drop(d, d->clients[i]);
    if (d->listen_fd >= 0) close(d->listen_fd);
    d->listen_fd = -1;
    d->down = true;
    /* A module that is gone drives nothing, and comes back from its power-on state. */
    const auv_dac_map *m = &d->layout;
    for (int i = 0; i < m->n_outputs; i++) d->map->tab_registers[m->ao_register + i] = auv_dac_output_count(m, 0.0);
    memset(d->map->tab_bits, 0, (size_t)m->n_coils);
}

int sim_dac_restart(sim_dac *d, char *err, size_t errlen)
{
    /* A context made for port 0 would pick another port: make one for the port
     * the clients know. libmodbus's listener sets SO_REUSEADDR, so it is free again at once. */
    modbus_t *ctx = modbus_new_tcp("127.0.0.1", d->port);
    if (!ctx) {
        snprintf(err, errlen, "modbus: cannot allocate the server: %s", modbus_strerror(errno));
        return -1;
    }
    modbus_set_indication_timeout(ctx, 0, 100000);
    modbus_free(d->ctx);
    d->ctx = ctx;
    d->listen_fd = modbus_tcp_listen(d->ctx, SIM_DAC_MAX_CLIENTS);
    if (d->listen_fd < 0) {
        snprintf(err, errlen, "modbus: cannot listen on 127.0.0.1:%d again: %s", d->port, modbus_strerror(errno));
        return -1;
    }
    d->down = false;
    d->returned = true;
    return 0;
}

void sim_dac_sample(sim_dac *d, const sim_world *w)
{
    const auv_dac_map *m = &d->layout;
    double depth = -w->body.position[2];
    double volts = depth / d->depth_b + d->depth_a + sim_noise_gauss(d->noise, d->pressure_noise);
    d->map->tab_input_registers[m->ai_register + d->pressure_channel] = auv_dac_input_count(m, volts);
    /* One battery: the supply bus the thrusters run on, and its divider on an analog input. */
    double battery = d->battery_start - d->battery_drain * w->time;
    if (battery < 0) battery = 0;
    double supply = battery + sim_noise_gauss(d->noise, d->supply_noise);
    d->map->tab_input_registers[m->supply_register] = auv_dac_supply_count(m, supply);
    const auv_safety_config *sc = &d->safety;
    if (sc->battery_channel != d->pressure_channel)
        d->map->tab_input_registers[m->ai_register + sc->battery_channel] =
            auv_dac_input_count(m, auv_safety_battery_input_volts(sc, supply));
    if (m->n_discrete > 0) {
        double t = w->time;
        bool pulled = d->kill_at >= 0 && t >= d->kill_at && !(d->kill_release_at >= d->kill_at && t >= d->kill_release_at);
        bool mission = d->mission_switch_at >= 0 && t >= d->mission_switch_at;
        bool leak = d->leak_at >= 0 && t >= d->leak_at;
        int bits = auv_safety_encode(sc, pulled, mission, leak);
        for (int i = 0; i < m->n_discrete; i++)
            d->map->tab_input_bits[m->di_register + i] = (uint8_t)((bits >> i) & 1);
    }
}

void sim_dac_outputs(const sim_dac *d, double *volts)
{
    const auv_dac_map *m = &d->layout;
    for (int i = 0; i < m->n_outputs && i < AUV_DAC_MAX_OUTPUTS; i++)
        volts[i] = auv_dac_output_volts(m, d->map->tab_registers[m->ao_register + i]);
}

bool sim_dac_dropper_pulsed(sim_dac *d)
{
    bool on = d->map->tab_bits[d->dropper_output] != 0;
    bool rising = on && !d->dropper_on;
    d->dropper_on = on;
    return rising;
}
