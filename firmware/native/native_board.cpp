// The native "board": the firmware as a Linux process for the simulator and for loopback
// tests. Host link on a pseudo-terminal, servo bus on a serial device (real time) or on the
// simulator's lockstep socket (simulated time), parameters in a file.
//
// Usage: program [--host-pty [--host-link-symlink PATH] | --host-link DEVICE]
//                [--servo-port DEVICE | --lockstep SOCKET] [--params FILE] [--watchdog-reset]
// With --host-pty the first line on stdout is "HOST_PTY <slave path>".
// SIGTERM/SIGINT end the process cleanly; SIGUSR1 presses the (virtual) stop button;
// SIGUSR2 hangs the main loop in a busy loop (a test of the watchdog, which then restarts
// the process: a new "HOST_PTY" line, and --watchdog-reset, which tells the new process why).
// ENTER_BOOTLOADER ends the process with exit code 42 (there is no bootloader here); the
// watchdog in a lockstep run with 43 (NativeWatchdog).
#include <fcntl.h>
#include <getopt.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "hal/board.hpp"
#include "native/native_seams.hpp"

namespace uavarm::native {
namespace {

volatile sig_atomic_t g_stop_requested = 0;
volatile sig_atomic_t g_button_presses = 0;
volatile sig_atomic_t g_hang_requested = 0;

void on_stop_signal(int) { g_stop_requested = 1; }
void on_button_signal(int) { g_button_presses = g_button_presses + 1; }
void on_hang_signal(int) { g_hang_requested = 1; }

void set_cloexec(int fd) {
    const int flags = fcntl(fd, F_GETFD);
    if (flags >= 0) fcntl(fd, F_SETFD, flags | FD_CLOEXEC);
}

[[noreturn]] void die(const char* what) {
    std::fprintf(stderr, "uavarm-native: %s: %s\n", what, std::strerror(errno));
    std::exit(2);
}

void set_raw(int fd) {
    termios tio{};
    if (tcgetattr(fd, &tio) == 0) {
        cfmakeraw(&tio);
        tcsetattr(fd, TCSANOW, &tio);
    }
    const int flags = fcntl(fd, F_GETFL);
    fcntl(fd, F_SETFL, flags | O_NONBLOCK);
}

class NativeBoard final : public hal::Board {
public:
    NativeBoard() : clock_(nullptr), lockstep_bus_(lockstep_) {}

    void init(int argc, char** argv);

    hal::Clock& clock() override { return clock_; }
    hal::HostLink& host_link() override { return link_; }
    hal::ServoBus& servo_bus() override {
        if (use_lockstep_) return lockstep_bus_;
        return *fd_bus_;
    }
    hal::ParamStore& param_store() override { return params_; }
    hal::Watchdog& watchdog() override { return dog_; }
    hal::BootInfo boot_info() const override { return boot_; }
    void set_led_mode(uint8_t mode) override { led_mode_ = mode; }
    bool stop_button_pressed() override {
        if (g_button_presses == 0) return false;
        g_button_presses = g_button_presses - 1;
        return true;
    }
    void wait_until_us(uint64_t t_us) override;
    void enter_bootloader() override {
        link_.flush();
        std::exit(42);
    }

private:
    void open_host_pty(const char* symlink_path);

    NativeClock clock_;
    LockstepChannel lockstep_;
    LockstepServoBus lockstep_bus_;
    FdHostLink link_;
    FileParamStore params_;
    NativeWatchdog dog_;
    hal::BootInfo boot_;
    FdServoBus* fd_bus_ = nullptr;
    bool use_lockstep_ = false;
    uint8_t led_mode_ = hal::kLedBooting;
    int host_slave_fd_ = -1;
};

void NativeBoard::open_host_pty(const char* symlink_path) {
    int master = -1;
    int slave = -1;
    char name[128] = {};
    if (openpty(&master, &slave, name, nullptr, nullptr) != 0) die("openpty");
    set_raw(slave);
    set_raw(master);
    set_cloexec(master);
    // Keep no slave fd open ourselves: the master then sees HUP exactly while no host has
    // the port open, which is how connected() works (like DTR on the real USB port).
    host_slave_fd_ = -1;
    ::close(slave);
    link_.attach(master);
    if (symlink_path != nullptr) {
        char tmp[512];
        std::snprintf(tmp, sizeof(tmp), "%s.new", symlink_path);
        ::unlink(tmp);
        if (::symlink(name, tmp) != 0 || ::rename(tmp, symlink_path) != 0) die("host-link symlink");
    }
    std::printf("HOST_PTY %s\n", name);
    std::fflush(stdout);
}

void NativeBoard::init(int argc, char** argv) {
    const char* host_link = nullptr;
    const char* host_symlink = nullptr;
    const char* servo_port = nullptr;
    const char* lockstep = nullptr;
    const char* params = nullptr;
    static const option kOptions[] = {
        {"host-pty", no_argument, nullptr, 'p'},
        {"host-link", required_argument, nullptr, 'l'},
        {"host-link-symlink", required_argument, nullptr, 's'},
        {"servo-port", required_argument, nullptr, 'b'},
        {"lockstep", required_argument, nullptr, 'k'},
        {"params", required_argument, nullptr, 'f'},
        {"watchdog-reset", no_argument, nullptr, 'w'},
        {nullptr, 0, nullptr, 0},
    };
    for (int c; (c = getopt_long(argc, argv, "", kOptions, nullptr)) != -1;) {
        switch (c) {
            case 'p': break;  // the default; accepted for explicit command lines
            case 'l': host_link = optarg; break;
            case 's': host_symlink = optarg; break;
            case 'b': servo_port = optarg; break;
            case 'k': lockstep = optarg; break;
            case 'f': params = optarg; break;
            case 'w':  // restarted by the watchdog (NativeWatchdog): report it
                boot_.watchdog_reset = true;
                boot_.reset_cause = 4;  // the board's code for its loop watchdog
                break;
            default:
                std::fprintf(stderr, "usage: %s [--host-pty [--host-link-symlink PATH] | "
                                     "--host-link DEV] [--servo-port DEV | --lockstep SOCK] "
                                     "[--params FILE] [--watchdog-reset]\n", argv[0]);
                std::exit(2);
        }
    }
    struct sigaction sa {};
    sa.sa_handler = on_stop_signal;
    sigaction(SIGTERM, &sa, nullptr);
    sigaction(SIGINT, &sa, nullptr);
    sa.sa_handler = on_button_signal;
    sigaction(SIGUSR1, &sa, nullptr);
    sa.sa_handler = on_hang_signal;
    sigaction(SIGUSR2, &sa, nullptr);
    signal(SIGPIPE, SIG_IGN);

    if (lockstep != nullptr) {
        if (!lockstep_.connect(lockstep)) die("lockstep socket");
        use_lockstep_ = true;
        set_cloexec(lockstep_.fd());
        clock_ = NativeClock(&lockstep_);
    }
    if (host_link != nullptr) {
        const int fd = ::open(host_link, O_RDWR | O_NOCTTY | O_CLOEXEC);
        if (fd < 0) die("host link");
        set_raw(fd);
        link_.attach(fd);
    } else {  // --host-pty is the default
        open_host_pty(host_symlink);
    }
    if (!use_lockstep_) {
        int fd = -1;
        if (servo_port != nullptr) {
            fd = ::open(servo_port, O_RDWR | O_NOCTTY | O_CLOEXEC);
            if (fd < 0) die("servo port");
            set_raw(fd);
        } else {
            // No servos attached: an idle pty keeps the bus seam real (every read times out).
            int slave = -1;
            if (openpty(&fd, &slave, nullptr, nullptr, nullptr) != 0) die("openpty (bus)");
            set_raw(fd);
            set_cloexec(fd);
            set_cloexec(slave);
        }
        static FdServoBus bus(fd, clock_);
        fd_bus_ = &bus;
    }
    params_.set_path(params);
    // In lockstep the simulator owns the session: a watchdog expiry ends the run instead.
    dog_.configure(argc, argv, !use_lockstep_);
}

void NativeBoard::wait_until_us(uint64_t t_us) {
    link_.flush();
    // The watchdog test's hang: spin without returning to the loop (so nothing feeds the
    // watchdog) until it restarts the process; SIGTERM still ends it.
    while (g_hang_requested != 0 && g_stop_requested == 0) {
    }
    if (g_stop_requested != 0) {
        std::exit(0);
    }
    if (use_lockstep_) {
        if (!lockstep_.yield_until(t_us)) std::exit(0);  // the simulator ended the run
        return;
    }
    const uint64_t now = clock_.now_us();
    if (t_us <= now) return;
    pollfd fds[2] = {{link_.fd(), POLLIN, 0}, {fd_bus_->fd(), POLLIN, 0}};
    nfds_t n = 2;
    // A pty master reports HUP while no host has the port open, which would end every
    // poll at once (a busy loop): then only the bus can wake us early.
    if (!link_.connected()) {
        fds[0] = fds[1];
        n = 1;
    }
    // ppoll: a µs-resolution timeout, so the loop listens for input all the way to its next
    // tick. (poll's timeout is in ms: a sub-ms rest used to be slept in usleep, deaf to the
    // host, and with a 1 kHz tick nearly every wait is shorter than 1 ms.)
    const uint64_t wait_us = t_us - now;
    timespec timeout{};
    timeout.tv_sec = static_cast<time_t>(wait_us / 1000000u);
    timeout.tv_nsec = static_cast<long>(wait_us % 1000000u) * 1000L;
    ::ppoll(fds, n, &timeout, nullptr);
}

}  // namespace
}  // namespace uavarm::native

namespace uavarm::hal {

Board& board_init(int argc, char** argv) {
    static native::NativeBoard board;
    board.init(argc, argv);
    return board;
}

}  // namespace uavarm::hal
