// Firmware CPU and stack budget, measured on an emulated Cortex-M3 (qemu mps2-an385 with
// -icount shift=4: every instruction takes 16 ns of virtual time, SysTick counts 25 MHz).
//
// The real application (firmware/core/app) runs on fake seams (host link queues, the fake
// Dynamixel bus with two fake XL-320s) against a scripted host: HELLO, heartbeats at 20 Hz,
// torque on, then joint moves back and forth, every other one retargeted mid-move (a replan
// of a moving arm). Its scheduler profiles every task with the board's cycle counter, which
// here counts instructions (SysTick ticks x 2.5). Printed as one JSON object for
// `uavarm bench` (bench/firmware_budget.py).
//
// Time as the application sees it is board time: the instructions it runs at 72 MHz and 1.5
// cycles per instruction (the budget's assumption: 48 a microsecond), so its loop timing and
// overrun detection behave as on the OpenCM 9.04. Work that is not the MCU's (the fake servos,
// which stand in for hardware, and the scripted host) is taken off both the instruction count
// and that clock.
#include <cstdint>
#include <cstdio>

#include "app/app_rig.hpp"

namespace {

volatile uint32_t* const kSystCsr = reinterpret_cast<volatile uint32_t*>(0xE000E010u);
volatile uint32_t* const kSystRvr = reinterpret_cast<volatile uint32_t*>(0xE000E014u);
volatile uint32_t* const kSystCvr = reinterpret_cast<volatile uint32_t*>(0xE000E018u);
// Instructions per SysTick tick at -icount shift=4: 40 ns / 16 ns.
constexpr uint32_t kInstrPer2Ticks = 5;
// Board time: 72 MHz / 1.5 cycles per instruction.
constexpr uint32_t kInstrPerBoardUs = 48;

// A 64-bit tick count from the 24-bit down-counter (read often enough never to miss a wrap).
class SysTickTime {
public:
    void start() {
        *kSystRvr = 0xFFFFFFu;
        *kSystCvr = 0;
        *kSystCsr = 5u;  // enable, processor clock, no interrupt
        last_ = *kSystCvr;
    }
    uint64_t ticks() {
        const uint32_t now = *kSystCvr;
        total_ += (last_ - now) & 0xFFFFFFu;
        last_ = now;
        return total_;
    }

private:
    uint32_t last_ = 0;
    uint64_t total_ = 0;
};

SysTickTime g_time;

// Ticks spent in work that is not the MCU's: off the instruction count and the clock.
uint64_t g_excluded_ticks = 0;

class Excluded {
public:
    Excluded() : t0_(g_time.ticks()) {}
    ~Excluded() { g_excluded_ticks += g_time.ticks() - t0_; }
    Excluded(const Excluded&) = delete;
    Excluded& operator=(const Excluded&) = delete;

private:
    uint64_t t0_;
};

uint64_t mcu_instructions() { return (g_time.ticks() - g_excluded_ticks) * kInstrPer2Ticks / 2; }

class BoardTimeClock final : public uavarm::hal::Clock {
public:
    uint64_t now_us() const override { return mcu_instructions() / kInstrPerBoardUs; }
};

// The fake servos run outside the count.
class ExcludedBus final : public uavarm::hal::ServoBus {
public:
    explicit ExcludedBus(uavarm::hal::ServoBus& inner) : inner_(inner) {}
    bool transmit(const uint8_t* data, size_t len) override {
        const Excluded x;
        return inner_.transmit(data, len);
    }
    bool transmitting() const override {
        const Excluded x;
        return inner_.transmitting();
    }
    size_t receive(uint8_t* buf, size_t max) override {
        const Excluded x;
        return inner_.receive(buf, max);
    }
    void flush_input() override {
        const Excluded x;
        inner_.flush_input();
    }
    uint32_t overruns() const override { return inner_.overruns(); }

private:
    uavarm::hal::ServoBus& inner_;
};

// The board's watchdog feed is one register write: nothing worth measuring.
class NoWatchdog final : public uavarm::hal::Watchdog {
public:
    void start() override {}
    void feed() override {}
    uint32_t timeout_us() const override { return 0; }
};

// The fake board of the app tests, with the emulated clock and instruction counter.
class BudgetBoard final : public uavarm::hal::Board {
public:
    explicit BudgetBoard(uavarm::testapp::FakeBoard& fake) : fake_(fake), bus_(fake.bus) {}
    uavarm::hal::Clock& clock() override { return clock_; }
    uavarm::hal::HostLink& host_link() override { return fake_.link; }
    uavarm::hal::ServoBus& servo_bus() override { return bus_; }
    uavarm::hal::ParamStore& param_store() override { return fake_.store; }
    uavarm::hal::Watchdog& watchdog() override { return dog_; }
    uavarm::hal::BootInfo boot_info() const override { return uavarm::hal::BootInfo{}; }
    void set_led_mode(uint8_t) override {}
    bool stop_button_pressed() override { return false; }
    void wait_until_us(uint64_t) override {}
    void enter_bootloader() override {}
    uint32_t cycle_count() override { return static_cast<uint32_t>(mcu_instructions()); }

private:
    uavarm::testapp::FakeBoard& fake_;
    ExcludedBus bus_;
    BoardTimeClock clock_;
    NoWatchdog dog_;
};

// Stack painting: everything between the lowest address we expect to reach and the current
// stack pointer gets a pattern; the first changed word from below is the high-water mark.
constexpr uint32_t kPaint = 0xA5A5A5A5u;
constexpr uint32_t kPaintBytes = 16384;
uint32_t* g_paint_low = nullptr;
uint32_t* g_paint_high = nullptr;

__attribute__((noinline)) void paint_stack() {
    const uintptr_t sp = reinterpret_cast<uintptr_t>(__builtin_frame_address(0));
    g_paint_high = reinterpret_cast<uint32_t*>((sp - 256u) & ~uintptr_t{3});  // spare this frame
    g_paint_low = g_paint_high - kPaintBytes / 4;
    for (uint32_t* p = g_paint_low; p < g_paint_high; ++p) *p = kPaint;
}

uint32_t stack_used_bytes() {
    uint32_t* p = g_paint_low;
    while (p < g_paint_high && *p == kPaint) ++p;
    return static_cast<uint32_t>(reinterpret_cast<uintptr_t>(g_paint_high) -
                                 reinterpret_cast<uintptr_t>(p));
}

uavarm::testapp::FakeBoard g_fake;
BudgetBoard g_board(g_fake);
uavarm::proto::FrameDecoder g_host_rx(uavarm::proto::Direction::kFwToHost);

template <class M>
void host_send(const M& m, uint16_t seq) {
    uint8_t wire[uavarm::proto::kMaxWireBytes];
    const size_t n = uavarm::proto::encode_message(m, seq, wire, sizeof(wire));
    g_fake.link.to_fw.push(wire, n);
}

void host_drain(uint32_t& frames) {
    uint8_t b[128];
    for (size_t n; (n = g_fake.link.to_host.pop(b, sizeof(b))) > 0;)
        for (size_t i = 0; i < n; ++i)
            if (g_host_rx.push(b[i]) == uavarm::proto::FrameDecoder::Event::kFrame) frames++;
}

}  // namespace

int main() {
    namespace proto = uavarm::proto;
    g_time.start();
    paint_stack();
    static uavarm::app::App app(g_board);
    app.begin();
    const uint64_t run_us = 4000000;
    uint16_t seq = 0;
    uint64_t next_hb = 0;
    uint32_t frames_to_host = 0;
    bool hello = false, torque = false;
    int moves = 0;
    int retargets = 0;
    uint64_t last_move_us = 0;
    uint32_t worst_step = 0;
    for (uint64_t now = g_board.clock().now_us(); now < run_us; now = g_board.clock().now_us()) {
        {
            const Excluded host_side;
            g_fake.fake_clock.t_us = now;
            g_fake.servo1.advance_to(now);
            g_fake.servo2.advance_to(now);
            if (!hello && now > 100000) {
                proto::Hello h;
                h.host_schema_hash = proto::kSchemaHash;
                host_send(h, ++seq);
                hello = true;
            }
            if (hello && now >= next_hb) {
                proto::Heartbeat hb;
                hb.host_time_us = static_cast<uint32_t>(now);
                host_send(hb, ++seq);
                next_hb = now + 50000;
            }
            if (hello && !torque && now > 200000) {
                proto::Torque t;
                t.enable = 1;
                host_send(t, ++seq);
                torque = true;
            }
            const uint64_t move_at = 400000u + 1500000u * static_cast<uint64_t>(moves);
            if (torque && now > move_at) {
                proto::SetJointTarget t;
                t.joint_angle_rad[0] = (moves % 2 == 0) ? 0.8f : -0.8f;
                t.joint_angle_rad[1] = (moves % 2 == 0) ? 3.6f : 2.7f;
                t.duration_s = 1.0f;
                host_send(t, ++seq);
                moves++;
                last_move_us = now;
            }
            // Every other move gets a new target 0.4 s in, as fast as the limits allow.
            if (moves > 0 && moves % 2 == 0 && retargets < moves / 2 &&
                now > last_move_us + 400000u) {
                proto::SetJointTarget t;
                t.joint_angle_rad[0] = 0.3f;
                t.joint_angle_rad[1] = 3.3f;
                host_send(t, ++seq);
                retargets++;
            }
        }
        const uint32_t c0 = g_board.cycle_count();
        app.step();
        const uint32_t step = g_board.cycle_count() - c0;
        if (step > worst_step) worst_step = step;
        {
            const Excluded host_side;
            host_drain(frames_to_host);
        }
        const uint64_t wake = app.next_wake_us();
        while (g_board.clock().now_us() < wake && g_board.clock().now_us() < run_us) {
        }
    }
    const auto& sched = app.scheduler();
    const double seconds = static_cast<double>(run_us) * 1e-6;
    std::printf("{\"virtual_s\": %.3f, \"frames_to_host\": %lu, \"mode\": %d, \"faults\": %lu, ",
                seconds, static_cast<unsigned long>(frames_to_host),
                static_cast<int>(app.mode()), static_cast<unsigned long>(app.faults_latched()));
    std::printf("\"retargets\": %d, \"worst_step_instructions\": %lu, ", retargets,
                static_cast<unsigned long>(worst_step));
    std::printf("\"stack_used_bytes\": %lu, \"tasks\": [", static_cast<unsigned long>(stack_used_bytes()));
    for (size_t i = 0; i < sched.count(); ++i) {
        const auto& t = sched.timing(i);
        std::printf("{\"name\": \"%s\", \"runs\": %lu, \"total_instructions\": %llu, "
                    "\"worst_instructions\": %lu, \"budget_us\": %lu, \"over_budget\": %lu}, ",
                    sched.name(i), static_cast<unsigned long>(t.runs),
                    static_cast<unsigned long long>(t.total_cycles),
                    static_cast<unsigned long>(t.worst_cycles),
                    static_cast<unsigned long>(sched.row(i).budget_us),
                    static_cast<unsigned long>(t.over_budget));
    }
    const auto& io = app.servo_io_timing();
    std::printf("{\"name\": \"servo_io\", \"runs\": %lu, \"total_instructions\": %llu, "
                "\"worst_instructions\": %lu}]}\n",
                static_cast<unsigned long>(io.runs),
                static_cast<unsigned long long>(io.total_cycles),
                static_cast<unsigned long>(io.worst_cycles));
    return 0;
}
