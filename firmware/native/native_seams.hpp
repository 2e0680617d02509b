// Native implementations of the firmware seams, for the SIL executable.
#pragma once

#include <time.h>

#include <cstddef>
#include <cstdint>

#include "hal/clock.hpp"
#include "hal/host_link.hpp"
#include "hal/param_store.hpp"
#include "hal/servo_bus.hpp"
#include "hal/watchdog.hpp"
#include "native/lockstep_channel.hpp"

namespace uavarm::native {

// Wall clock (CLOCK_MONOTONIC) or simulator time in a lockstep run.
class NativeClock final : public hal::Clock {
public:
    explicit NativeClock(const LockstepChannel* lockstep) : lockstep_(lockstep) {}
    uint64_t now_us() const override;

private:
    const LockstepChannel* lockstep_;
};

// Host link over a file descriptor (a pty master we created, or a tty we opened), with a
// user-space transmit queue so that a slow reader never blocks the control loop.
class FdHostLink final : public hal::HostLink {
public:
    void attach(int fd) { fd_ = fd; }
    int fd() const { return fd_; }
    size_t read(uint8_t* buf, size_t max) override;
    size_t write(const uint8_t* data, size_t len) override;
    size_t write_space() const override { return sizeof(tx_) - tx_len_; }
    bool connected() const override;
    // Moves queued bytes to the fd as far as it takes them.
    void flush();

private:
    int fd_ = -1;
    uint8_t tx_[16384] = {};
    size_t tx_len_ = 0;
};

// Servo bus on a serial device (real time: e.g. the pty of `uavarm sim servos --pty`).
class FdServoBus final : public hal::ServoBus {
public:
    FdServoBus(int fd, const hal::Clock& clock) : fd_(fd), clock_(clock) {}
    bool transmit(const uint8_t* data, size_t len) override;
    bool transmitting() const override;
    size_t receive(uint8_t* buf, size_t max) override;
    void flush_input() override;
    uint32_t overruns() const override { return 0; }
    // The virtual servos are a process on the other end of a pty: on a loaded machine it
    // answers milliseconds late, which a real XL-320 never does. Without this the master
    // times out replies that are merely late and the SIL run sees servo faults (and a boot
    // that waits) that the board would not.
    uint32_t reply_latency_us() const override { return kPtyReplyLatencyUs; }
    static constexpr uint32_t kPtyReplyLatencyUs = 10000;
    int fd() const { return fd_; }

private:
    int fd_;
    const hal::Clock& clock_;
    uint64_t tx_end_us_ = 0;
};

// Servo bus through the lockstep channel: bytes go to the simulator's virtual servos with
// their simulated wire time (1 Mbps, 10 bits a byte).
class LockstepServoBus final : public hal::ServoBus {
public:
    explicit LockstepServoBus(LockstepChannel& channel) : channel_(channel) {}
    bool transmit(const uint8_t* data, size_t len) override;
    bool transmitting() const override { return channel_.now_us() < tx_end_us_; }
    size_t receive(uint8_t* buf, size_t max) override { return channel_.take_bus_rx(buf, max); }
    void flush_input() override;
    uint32_t overruns() const override { return channel_.dropped(); }

private:
    LockstepChannel& channel_;
    uint64_t tx_end_us_ = 0;
};

// Parameters in a file, replaced atomically (write a temporary file, then rename), so an
// interrupted save keeps the previous file: the same guarantee as the board's A/B pages.
class FileParamStore final : public hal::ParamStore {
public:
    void set_path(const char* path) { path_ = path; }
    hal::StoreStatus load(uint8_t* buf, size_t max, size_t& len) override;
    hal::StoreStatus save(const uint8_t* data, size_t len) override;
    size_t capacity() const override { return 1024; }

private:
    const char* path_ = nullptr;
};

// The SIL process's loop watchdog: a timer on the process's CPU time (POSIX
// CLOCK_PROCESS_CPUTIME_ID). A loop that spins without feeding it (a hang) uses CPU time and
// expires it after kTimeoutUs of it; a process that is stopped (SIGSTOP) or descheduled on a
// busy machine uses none, so those stalls are left to the application's own stall handling
// and heartbeat failsafe, which is what they test. On expiry the process restarts itself:
// execve of /proc/self/exe with its own arguments plus --watchdog-reset (every descriptor it
// opened is close-on-exec: the host sees its port go away and, through --host-link-symlink,
// come back, as a board after a reset), and the new process reports the reset (HELLO_REPLY
// reset_cause 4, WATCHDOG_RESET). In a lockstep run, where the simulator owns the session,
// it exits with kExitCode instead.
class NativeWatchdog final : public hal::Watchdog {
public:
    static constexpr uint32_t kTimeoutUs = 500000;  // of CPU time
    static constexpr int kExitCode = 43;

    // The command line to restart with; restart false: exit with kExitCode on expiry.
    void configure(int argc, char** argv, bool restart);
    void start() override;
    void feed() override;
    uint32_t timeout_us() const override { return started_ ? kTimeoutUs : 0u; }

private:
    bool started_ = false;
    bool have_timer_ = false;
    timer_t timer_{};
};

}  // namespace uavarm::native
