// chai3d_device.cpp: the sphaptic C API (client-c/include/sphaptic.h) in
// the shapes a CHAI3D or OpenHaptics program already has.
//
// - cSphapticDevice: a cGenericHapticDevice-style class (open / close /
//   getPosition / setForce) that puts the physical device's tool into the
//   sphaptic fluid: getPosition() reads the hardware and sends the pose to
//   the server without waiting; setForce() adds the fluid's newest force
//   (held, then zeroed by the SDK's watchdog when answers stop) to the
//   application's own and commands the sum to the hardware. RAII: the
//   destructor closes it, commanding zero force.
// - servo(): an OpenHaptics-style servo callback, HDCallbackCode (void *),
//   that runs one tick of that device; main() drives it at 1 kHz as
//   hdScheduleAsynchronous would.
//
// Neither CHAI3D nor OpenHaptics is installed here: the few declarations
// this file needs from them are minimal STAND-INS, marked as such below.
// With the real SDKs, delete the stand-ins, include <chai3d.h> /
// <HD/hd.h>, and derive from chai3d::cGenericHapticDevice.
//
// Build (from the repository root, after `cargo build --release`):
//   c++ -O2 -std=c++17 -Iclient-c/include client-sdk/examples/chai3d_device.cpp
//       -Ltarget/release -lsphaptic_client_c -Wl,-rpath,$PWD/target/release
//       -o chai3d_device
// (one command line).
// Run against `sphaptic-server serve --instance lab`:
//   ./chai3d_device lab - 3000
//
// Usage: chai3d_device INSTANCE [IOX2_PREFIX|-] [DURATION_MS]

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <memory>
#include <stdexcept>
#include <string>

#include "sphaptic.h"

// ---- STAND-INS for CHAI3D (chai3d.h): just what this example uses --------
namespace chai3d_standin {

/// Stand-in for chai3d::cVector3d.
struct cVector3d {
    double x = 0.0, y = 0.0, z = 0.0;
    cVector3d() = default;
    cVector3d(double x_, double y_, double z_) : x(x_), y(y_), z(z_) {}
    cVector3d operator+(const cVector3d &o) const { return {x + o.x, y + o.y, z + o.z}; }
    double length() const { return std::sqrt(x * x + y * y + z * z); }
};

/// Stand-in for chai3d::cGenericHapticDevice (its core virtual calls).
class cGenericHapticDevice {
  public:
    virtual ~cGenericHapticDevice() = default;
    virtual bool open() = 0;
    virtual bool close() = 0;
    virtual bool getPosition(cVector3d &position) = 0;
    virtual bool setForce(const cVector3d &force) = 0;
};

} // namespace chai3d_standin

// ---- STAND-INS for OpenHaptics (HD/hd.h): just what this example uses ----
typedef unsigned int HDCallbackCode;
#define HD_CALLBACK_DONE 0
#define HD_CALLBACK_CONTINUE 1
#define HDCALLBACK
// --------------------------------------------------------------------------

using chai3d_standin::cGenericHapticDevice;
using chai3d_standin::cVector3d;

namespace {

/// The hardware of this example: a scripted hand (hold above the water of
/// the default scene, dip until immersed, hold) standing in for a real
/// device driver; it remembers the force it was commanded.
class cScriptedHand : public cGenericHapticDevice {
  public:
    explicit cScriptedHand(double duration_s) : duration_(duration_s) {}
    bool open() override {
        start_ns_ = sphaptic_now_ns();
        return true;
    }
    bool close() override { return true; }
    bool getPosition(cVector3d &position) override {
        const double t = elapsed(), t0 = 0.2 * duration_, t1 = 0.47 * duration_;
        const double above = 0.14, immersed = 0.035;
        double z = above;
        if (t >= t1)
            z = immersed;
        else if (t >= t0)
            z = above + (immersed - above) * (t - t0) / (t1 - t0);
        position = cVector3d(0.0, 0.0, z);
        return true;
    }
    bool setForce(const cVector3d &force) override {
        commanded = force;
        return true;
    }
    double elapsed() const { return (double)(sphaptic_now_ns() - start_ns_) * 1e-9; }

    cVector3d commanded;

  private:
    double duration_;
    uint64_t start_ns_ = 0;
};

/// A failed C API call as an exception carrying the library's message.
struct SphapticError : std::runtime_error {
    SphapticError(const char *what, SphapticResult rc)
        : std::runtime_error(std::string(what) + " failed (code " + std::to_string((int)rc) +
                             "): " + sphaptic_last_error_message()),
          code(rc) {}
    SphapticResult code;
};

void check(const char *what, SphapticResult rc) {
    if (rc != SPHAPTIC_RESULT_OK) throw SphapticError(what, rc);
}

struct ClientCloser {
    void operator()(SphapticClient *c) const { sphaptic_close(c); }
};
struct WatchdogFreer {
    void operator()(SphapticWatchdog *w) const { sphaptic_watchdog_free(w); }
};

} // namespace

/// A haptic device whose tool is in the sphaptic fluid (see the top of the
/// file). Use it from one thread: the servo thread that opens it.
class cSphapticDevice : public cGenericHapticDevice {
  public:
    cSphapticDevice(cGenericHapticDevice &hardware, const SphapticOptions &options,
                    uint64_t watchdog_timeout_us = 10000)
        : hardware_(hardware), options_(options), watchdog_timeout_us_(watchdog_timeout_us) {}
    ~cSphapticDevice() override { close(); }
    cSphapticDevice(const cSphapticDevice &) = delete;
    cSphapticDevice &operator=(const cSphapticDevice &) = delete;

    /// Opens the hardware and connects to the server; false (with
    /// lastError()) if either fails.
    bool open() override {
        try {
            if (!hardware_.open()) throw std::runtime_error("the hardware did not open");
            SphapticClient *client = nullptr;
            check("connect", sphaptic_connect(&options_, &client));
            client_.reset(client);
            SphapticWatchdog *watchdog = nullptr;
            check("watchdog", sphaptic_watchdog_new(watchdog_timeout_us_, &watchdog));
            watchdog_.reset(watchdog);
            return true;
        } catch (const std::exception &e) {
            error_ = e.what();
            client_.reset();
            return false;
        }
    }

    /// Commands zero force, closes the connection and the hardware.
    bool close() override {
        if (!client_) return true;
        hardware_.setForce(cVector3d());
        watchdog_.reset();
        client_.reset();
        return hardware_.close();
    }

    /// Reads the hardware and sends its position to the server (no wait).
    bool getPosition(cVector3d &position) override {
        if (!client_ || !hardware_.getPosition(position)) return false;
        SphapticPose pose = sphaptic_pose_default();
        pose.position[0] = position.x;
        pose.position[1] = position.y;
        pose.position[2] = position.z;
        return ok("send pose", sphaptic_send_pose(client_.get(), &pose, nullptr));
    }

    /// Commands `force` plus the fluid's newest force (through the watchdog)
    /// to the hardware.
    bool setForce(const cVector3d &force) override {
        if (!client_) return false;
        SphapticForce answer;
        SphapticResult rc = sphaptic_latest_force(client_.get(), &answer);
        const bool fresh = rc == SPHAPTIC_RESULT_OK;
        if (!fresh && rc != SPHAPTIC_RESULT_NO_NEW_FORCE && !ok("latest force", rc)) {
            hardware_.setForce(cVector3d());
            return false;
        }
        answers += fresh;
        double fluid[3];
        // A 3-DOF device: the torque is not asked for (NULL).
        sphaptic_watchdog_filter(watchdog_.get(), fresh ? &answer : nullptr, sphaptic_now_ns(),
                                 fluid, nullptr);
        fluidForce = cVector3d(fluid[0], fluid[1], fluid[2]);
        return hardware_.setForce(force + fluidForce);
    }

    /// The server's status (waits up to `timeout_us` for the first).
    SphapticServerStatus status(uint64_t timeout_us) {
        SphapticServerStatus s;
        check("status", sphaptic_status(client_.get(), timeout_us, &s));
        return s;
    }

    uint64_t watchdogTrips() const { return sphaptic_watchdog_trips(watchdog_.get()); }
    const std::string &lastError() const { return error_; }

    /// The fluid's force of the last setForce() (N).
    cVector3d fluidForce;
    /// Ticks whose setForce() found a new answer.
    long answers = 0;

  private:
    bool ok(const char *what, SphapticResult rc) {
        if (rc == SPHAPTIC_RESULT_OK) return true;
        error_ = SphapticError(what, rc).what();
        return false;
    }

    cGenericHapticDevice &hardware_;
    SphapticOptions options_;
    uint64_t watchdog_timeout_us_;
    std::unique_ptr<SphapticClient, ClientCloser> client_;
    std::unique_ptr<SphapticWatchdog, WatchdogFreer> watchdog_;
    std::string error_;
};

namespace {

/// What the servo callback works on.
struct ServoState {
    cSphapticDevice *device;
    cScriptedHand *hand;
    double duration_s;
    long ticks = 0;
    long non_finite = 0;
    double above_max = 0.0, immersed_max = 0.0;
    bool failed = false;
};

} // namespace

/// An OpenHaptics-style servo callback: one device tick, as in a
/// hdScheduleAsynchronous loop (hdBeginFrame / read / write / hdEndFrame).
HDCallbackCode HDCALLBACK servo(void *data) {
    ServoState &s = *static_cast<ServoState *>(data);
    cVector3d position;
    if (!s.device->getPosition(position) || !s.device->setForce(cVector3d())) {
        s.failed = true;
        return HD_CALLBACK_DONE;
    }
    const cVector3d &f = s.device->fluidForce;
    const double t = s.hand->elapsed(), magnitude = f.length();
    if (!std::isfinite(magnitude)) s.non_finite++;
    if (t < 0.2 * s.duration_s && magnitude > s.above_max) s.above_max = magnitude;
    if (t > 0.47 * s.duration_s && magnitude > s.immersed_max) s.immersed_max = magnitude;
    if (++s.ticks % 100 == 0)
        std::printf("t=%.3f z=%.4f force=(%.4f, %.4f, %.4f)\n", t, position.z, f.x, f.y, f.z);
    return t < s.duration_s ? HD_CALLBACK_CONTINUE : HD_CALLBACK_DONE;
}

int main(int argc, char **argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: %s INSTANCE [IOX2_PREFIX|-] [DURATION_MS]\n", argv[0]);
        return 2;
    }
    SphapticOptions options = sphaptic_options_default();
    options.instance = argv[1];
    options.iceoryx2_prefix = (argc > 2 && std::strcmp(argv[2], "-") != 0) ? argv[2] : nullptr;
    options.connect_timeout_us = 5000000;
    const double duration_s = (argc > 3 ? std::atof(argv[3]) : 3000.0) * 1e-3;

    cScriptedHand hand(duration_s);
    cSphapticDevice device(hand, options);
    if (!device.open()) {
        std::fprintf(stderr, "open failed: %s\n", device.lastError().c_str());
        return 1;
    }
    std::printf("connected instance=%s probe=%u protocol=v%u\n", argv[1], options.probe_id,
                sphaptic_protocol_version());

    // Stand-in for hdScheduleAsynchronous(servo, &state, HD_MAX_SCHEDULER_PRIORITY)
    // and hdStartScheduler(): call servo() every millisecond until it is done.
    ServoState state{&device, &hand, duration_s};
    uint64_t due = sphaptic_now_ns();
    while (servo(&state) == HD_CALLBACK_CONTINUE) {
        due += 1000000;
        const uint64_t now = sphaptic_now_ns();
        if (due + 1000000 < now) due = now; // after a stall, skip missed ticks
        timespec ts{(time_t)(due / 1000000000u), (long)(due % 1000000000u)};
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
    }
    if (state.failed) {
        std::fprintf(stderr, "servo failed: %s\n", device.lastError().c_str());
        return 1;
    }
    try {
        const SphapticServerStatus s = device.status(3000000);
        std::printf("status particles=%llu fluid=%s connected_probes=%u\n",
                    (unsigned long long)s.particle_count, s.fluid_method, s.connected_probes);
    } catch (const SphapticError &e) {
        std::fprintf(stderr, "%s\n", e.what());
        return 1;
    }
    std::printf("summary ticks=%ld answered=%ld non_finite=%ld above_max_force=%.5f "
                "immersed_max_force=%.5f watchdog_trips=%llu\n",
                state.ticks, device.answers, state.non_finite, state.above_max,
                state.immersed_max, (unsigned long long)device.watchdogTrips());
    device.close();
    const bool zeroed = hand.commanded.length() == 0.0;
    std::printf("closed, hardware force zeroed=%s\n", zeroed ? "yes" : "no");
    return state.non_finite != 0 || !zeroed;
}
