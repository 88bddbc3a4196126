/*
 * probe.c: a 1 kHz device loop in C against a sphaptic server, through the
 * C API (client-c/include/sphaptic.h).
 *
 * The probe starts above the water of the default haptic scene (surface at
 * z = 0.08 m, probe radius 3 cm), dips until fully immersed and holds
 * there. Each tick exchanges the pose for a force with a deadline, passes
 * the answer (or its absence) through the watchdog and "commands" the
 * result; every 100 ms it prints the force. At the end it reads the server
 * status, pauses and resumes the simulation, and prints a summary.
 *
 * Build (from the repository root, after `cargo build --release`):
 *   cc -O2 -Iclient-c/include client-sdk/examples/probe.c \
 *      target/release/libsphaptic_client_c.a \
 *      -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc -o probe
 * Run against `sphaptic-server serve --instance lab`:
 *   ./probe lab - 3000
 *
 * Usage: probe INSTANCE [IOX2_PREFIX|-] [DURATION_MS]
 */
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "sphaptic.h"

static const double Z_ABOVE = 0.14;   /* probe bottom 3 cm above the water */
static const double Z_IMMERSED = 0.035; /* 1.5 radii below the surface */
static const uint64_t PERIOD_NS = 1000000; /* 1 kHz */
static const uint64_t DEADLINE_US = 5000;  /* generous on a loaded machine */
static const uint64_t WATCHDOG_US = 10000; /* zero force after 10 ms silence */

static int failed(const char *what, SphapticResult rc) {
    fprintf(stderr, "%s failed (code %d): %s\n", what, (int)rc, sphaptic_last_error_message());
    return 1;
}

/* Height and vertical velocity at time t of a run of `duration` s: hold
 * above for 20 %, descend over 27 %, hold immersed for the rest. */
static void trajectory(double t, double duration, double *z, double *vz) {
    double t0 = 0.2 * duration, t1 = 0.47 * duration;
    if (t < t0) {
        *z = Z_ABOVE;
        *vz = 0.0;
    } else if (t < t1) {
        double v = (Z_IMMERSED - Z_ABOVE) / (t1 - t0);
        *z = Z_ABOVE + v * (t - t0);
        *vz = v;
    } else {
        *z = Z_IMMERSED;
        *vz = 0.0;
    }
}

static void sleep_until_ns(uint64_t t) {
    struct timespec ts = {(time_t)(t / 1000000000u), (long)(t % 1000000000u)};
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL);
}

int main(int argc, char **argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: %s INSTANCE [IOX2_PREFIX|-] [DURATION_MS]\n", argv[0]);
        return 2;
    }
    SphapticOptions options = sphaptic_options_default();
    options.instance = argv[1];
    options.iceoryx2_prefix = (argc > 2 && strcmp(argv[2], "-") != 0) ? argv[2] : NULL;
    options.connect_timeout_us = 5000000;
    double duration = (argc > 3 ? atof(argv[3]) : 3000.0) * 1e-3;

    SphapticClient *client = NULL;
    SphapticResult rc = sphaptic_connect(&options, &client);
    if (rc != SPHAPTIC_RESULT_OK) return failed("connect", rc);
    printf("connected instance=%s probe=%u protocol=v%u\n", argv[1], options.probe_id,
           sphaptic_protocol_version());

    SphapticWatchdog *watchdog = NULL;
    rc = sphaptic_watchdog_new(WATCHDOG_US, &watchdog);
    if (rc != SPHAPTIC_RESULT_OK) return failed("watchdog", rc);

    long ticks = 0, answered = 0, non_finite = 0;
    double above_max = 0.0, immersed_max = 0.0; /* largest |force| (N) */
    uint64_t start = sphaptic_now_ns(), due = start;
    uint64_t end = start + (uint64_t)(duration * 1e9);
    int status = 0;
    while (due < end) {
        sleep_until_ns(due);
        double t = (double)(sphaptic_now_ns() - start) * 1e-9;
        SphapticPose pose = sphaptic_pose_default();
        trajectory(t, duration, &pose.position[2], &pose.linear_velocity[2]);
        pose.flags = SPHAPTIC_POSE_HAS_VELOCITY;
        pose.client_time_ns = sphaptic_now_ns();

        SphapticForce answer;
        rc = sphaptic_exchange(client, &pose, DEADLINE_US, &answer);
        if (rc != SPHAPTIC_RESULT_OK && rc != SPHAPTIC_RESULT_TIMEOUT) {
            status = failed("exchange", rc);
            break;
        }
        double force[3], torque[3];
        sphaptic_watchdog_filter(watchdog, rc == SPHAPTIC_RESULT_OK ? &answer : NULL,
                                 sphaptic_now_ns(), force, torque);
        /* A real device would be commanded `force` (and a 6-DOF one `torque`) here. */
        ticks++;
        answered += rc == SPHAPTIC_RESULT_OK;
        if (!isfinite(force[0]) || !isfinite(force[1]) || !isfinite(force[2])) non_finite++;
        double magnitude = sqrt(force[0] * force[0] + force[1] * force[1] + force[2] * force[2]);
        if (t < 0.2 * duration && magnitude > above_max) above_max = magnitude;
        if (t > 0.47 * duration && magnitude > immersed_max) immersed_max = magnitude;
        if (ticks % 100 == 0)
            printf("t=%.3f z=%.4f force=(%.4f, %.4f, %.4f)\n", t, pose.position[2], force[0],
                   force[1], force[2]);
        due += PERIOD_NS;
        /* After a stall, skip the missed ticks instead of bursting. */
        uint64_t now = sphaptic_now_ns();
        if (due + PERIOD_NS < now) due = now;
    }
    /* The loop is over: a real device would be commanded zero force here. */

    SphapticServerStatus server;
    rc = sphaptic_status(client, 3000000, &server);
    if (rc == SPHAPTIC_RESULT_OK)
        printf("status particles=%llu fluid=%s solver_rate_hz=%.0f real_time_factor=%.2f\n",
               (unsigned long long)server.particle_count, server.fluid_method,
               server.solver_rate_hz, server.real_time_factor);
    else
        status = failed("status", rc);

    SphapticControlReply reply;
    rc = sphaptic_control(client, SPHAPTIC_CONTROL_COMMAND_PAUSE, NULL, NULL, 3000000, &reply);
    if (rc == SPHAPTIC_RESULT_OK)
        rc = sphaptic_control(client, SPHAPTIC_CONTROL_COMMAND_RESUME, NULL, NULL, 3000000,
                              &reply);
    if (rc == SPHAPTIC_RESULT_OK)
        printf("control pause+resume ok\n");
    else
        status = failed("control", rc);

    printf("summary ticks=%ld answered=%ld non_finite=%ld above_max_force=%.5f "
           "immersed_max_force=%.5f watchdog_trips=%llu\n",
           ticks, answered, non_finite, above_max, immersed_max,
           (unsigned long long)sphaptic_watchdog_trips(watchdog));
    sphaptic_watchdog_free(watchdog);
    rc = sphaptic_close(client);
    if (rc != SPHAPTIC_RESULT_OK) return failed("close", rc);
    return status != 0 || non_finite != 0;
}
