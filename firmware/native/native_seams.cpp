#include "native/native_seams.hpp"

#include "core/board/crc32.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>

extern char** environ;

namespace uavarm::native {

namespace {
constexpr uint64_t kUsPerByte = 10;  // 1 Mbps, 8N1: 10 bits a byte

// The restart command line of the watchdog (static: the signal handler uses it).
constexpr int kMaxArgs = 64;
char* g_restart_argv[kMaxArgs + 2] = {};
char g_reset_flag[] = "--watchdog-reset";
bool g_restart = true;

void on_watchdog_expired(int) {
    // Async-signal-safe only: write, execve, _exit.
    static const char kMsg[] = "uavarm-native: loop watchdog expired, restarting\n";
    static const char kExit[] = "uavarm-native: loop watchdog expired\n";
    if (g_restart && g_restart_argv[0] != nullptr) {
        (void)!::write(2, kMsg, sizeof(kMsg) - 1);
        ::execve("/proc/self/exe", g_restart_argv, environ);
    }
    (void)!::write(2, kExit, sizeof(kExit) - 1);
    ::_exit(NativeWatchdog::kExitCode);
}

constexpr uint8_t kStoreMagic[4] = {'U', 'A', 'P', '1'};
}  // namespace

uint64_t NativeClock::now_us() const {
    if (lockstep_ != nullptr) return lockstep_->now_us();
    // Time since this process started, like a board's clock since reset: a restarted
    // firmware is seen by the host as a reset (its clock and uptime go back to zero).
    const auto mono_us = [] {
        timespec ts{};
        clock_gettime(CLOCK_MONOTONIC, &ts);
        return static_cast<uint64_t>(ts.tv_sec) * 1000000u +
               static_cast<uint64_t>(ts.tv_nsec) / 1000u;
    };
    static const uint64_t start_us = mono_us();
    return mono_us() - start_us;
}

size_t FdHostLink::read(uint8_t* buf, size_t max) {
    if (fd_ < 0) return 0;
    const ssize_t n = ::read(fd_, buf, max);
    return n > 0 ? static_cast<size_t>(n) : 0;
}

size_t FdHostLink::write(const uint8_t* data, size_t len) {
    const size_t room = sizeof(tx_) - tx_len_;
    const size_t n = len < room ? len : room;
    std::memcpy(tx_ + tx_len_, data, n);
    tx_len_ += n;
    flush();
    return n;
}

void FdHostLink::flush() {
    if (fd_ < 0 || tx_len_ == 0) return;
    const ssize_t n = ::write(fd_, tx_, tx_len_);
    if (n <= 0) {
        // Nobody is reading (pty slave closed): drop what is queued, like a USB CDC port
        // with no host. Telemetry is best effort; commands are retried by the host.
        if (n < 0 && (errno == EIO || errno == EPIPE)) tx_len_ = 0;
        return;
    }
    std::memmove(tx_, tx_ + n, tx_len_ - static_cast<size_t>(n));
    tx_len_ -= static_cast<size_t>(n);
}

bool FdHostLink::connected() const {
    if (fd_ < 0) return false;
    pollfd p{fd_, POLLOUT, 0};
    if (::poll(&p, 1, 0) < 0) return false;
    return (p.revents & POLLHUP) == 0;  // a pty master sees HUP while no slave is open
}

bool FdServoBus::transmit(const uint8_t* data, size_t len) {
    if (transmitting()) return false;
    size_t done = 0;
    for (int tries = 0; done < len && tries < 100; ++tries) {
        const ssize_t n = ::write(fd_, data + done, len - done);
        if (n > 0) done += static_cast<size_t>(n);
        else if (n < 0 && errno != EAGAIN && errno != EINTR) return false;
    }
    tx_end_us_ = clock_.now_us() + kUsPerByte * len;
    return done == len;
}

bool FdServoBus::transmitting() const { return clock_.now_us() < tx_end_us_; }

size_t FdServoBus::receive(uint8_t* buf, size_t max) {
    const ssize_t n = ::read(fd_, buf, max);
    return n > 0 ? static_cast<size_t>(n) : 0;
}

void FdServoBus::flush_input() { tcflush(fd_, TCIFLUSH); }

bool LockstepServoBus::transmit(const uint8_t* data, size_t len) {
    if (transmitting()) return false;
    const uint64_t end_us = channel_.now_us() + kUsPerByte * len;
    // A reply starts after our last byte at the earliest and takes a byte time to arrive.
    if (!channel_.send_bus_tx(data, len, end_us, end_us + kUsPerByte)) return false;
    tx_end_us_ = end_us;
    return true;
}

void LockstepServoBus::flush_input() {
    uint8_t sink[256];
    for (int i = 0; i < 64 && channel_.take_bus_rx(sink, sizeof(sink)) > 0; ++i) {
    }
}

hal::StoreStatus FileParamStore::load(uint8_t* buf, size_t max, size_t& len) {
    len = 0;
    if (path_ == nullptr) return hal::StoreStatus::kEmpty;
    FILE* f = std::fopen(path_, "rb");
    if (f == nullptr) return hal::StoreStatus::kEmpty;
    uint8_t header[12];
    uint8_t data[1024];
    const size_t got = std::fread(header, 1, sizeof(header), f);
    size_t n = 0;
    uint32_t size = 0;
    uint32_t crc = 0;
    bool ok = got == sizeof(header) && std::memcmp(header, kStoreMagic, 4) == 0;
    if (ok) {
        std::memcpy(&size, header + 4, 4);
        std::memcpy(&crc, header + 8, 4);
        ok = size <= sizeof(data) && size <= max;
    }
    if (ok) {
        n = std::fread(data, 1, size, f);
        ok = n == size && board::crc32(data, size) == crc;
    }
    std::fclose(f);
    if (!ok) return hal::StoreStatus::kCorrupt;
    std::memcpy(buf, data, size);
    len = size;
    return hal::StoreStatus::kOk;
}

hal::StoreStatus FileParamStore::save(const uint8_t* data, size_t len) {
    if (path_ == nullptr) return hal::StoreStatus::kWriteFailed;
    if (len > capacity()) return hal::StoreStatus::kTooLarge;
    char tmp[512];
    if (std::snprintf(tmp, sizeof(tmp), "%s.tmp", path_) >= static_cast<int>(sizeof(tmp)))
        return hal::StoreStatus::kWriteFailed;
    FILE* f = std::fopen(tmp, "wb");
    if (f == nullptr) return hal::StoreStatus::kWriteFailed;
    uint8_t header[12];
    std::memcpy(header, kStoreMagic, 4);
    const uint32_t size = static_cast<uint32_t>(len);
    const uint32_t crc = board::crc32(data, len);
    std::memcpy(header + 4, &size, 4);
    std::memcpy(header + 8, &crc, 4);
    bool ok = std::fwrite(header, 1, sizeof(header), f) == sizeof(header) &&
              std::fwrite(data, 1, len, f) == len;
    ok = (std::fflush(f) == 0) && ok;
    ok = (::fsync(fileno(f)) == 0) && ok;
    ok = (std::fclose(f) == 0) && ok;
    if (!ok || std::rename(tmp, path_) != 0) return hal::StoreStatus::kWriteFailed;
    return hal::StoreStatus::kOk;
}

void NativeWatchdog::configure(int argc, char** argv, bool restart) {
    g_restart = restart;
    int n = 0;
    bool flagged = false;
    for (int i = 0; i < argc && n < kMaxArgs; ++i) {
        g_restart_argv[n++] = argv[i];
        if (std::strcmp(argv[i], g_reset_flag) == 0) flagged = true;
    }
    if (!flagged) g_restart_argv[n++] = g_reset_flag;
    g_restart_argv[n] = nullptr;
}

void NativeWatchdog::start() {
    if (started_) return;
    struct sigaction sa {};
    sa.sa_handler = on_watchdog_expired;
    sigaction(SIGALRM, &sa, nullptr);
    // A process started by the handler's execve inherits its blocked SIGALRM.
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGALRM);
    sigprocmask(SIG_UNBLOCK, &set, nullptr);
    sigevent ev{};
    ev.sigev_notify = SIGEV_SIGNAL;
    ev.sigev_signo = SIGALRM;
    have_timer_ = timer_create(CLOCK_PROCESS_CPUTIME_ID, &ev, &timer_) == 0;
    if (!have_timer_) std::fprintf(stderr, "uavarm-native: no CPU-time timer: no watchdog\n");
    started_ = true;
    feed();
}

void NativeWatchdog::feed() {
    if (!have_timer_) return;
    itimerspec spec{};
    spec.it_value.tv_sec = kTimeoutUs / 1000000u;
    spec.it_value.tv_nsec = static_cast<long>(kTimeoutUs % 1000000u) * 1000L;
    timer_settime(timer_, 0, &spec, nullptr);
}

}  // namespace uavarm::native
