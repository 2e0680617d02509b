// The OpenCM 9.04 (C type) board: the hal::Board seams on the STM32F103CB.
//
//   clock       TIM2 microseconds + SysTick 1 kHz tick        (clock_tim2)
//   host link   USB CDC-ACM, VID:PID 0xFFF1:0xFF48             (core/usb + usb_fs_dcd)
//   servo bus   USART1 on PB6/PB7, direction PB5, 1 Mbps        (core/board + dxl_usart1)
//   params      A/B records in the last two flash pages         (core/board + flash_pages_f1)
//   watchdog    WWDG, 58 ms, fed by the healthy main loop          (watchdog_wwdg)
//   LED PB9 (active low), button PC15 (high = pressed, pull-down), bootloader via IWDG.
#include <cstdint>

#include "core/board/ab_param_store.hpp"
#include "core/board/debounce.hpp"
#include "core/board/fault_record.hpp"
#include "core/board/half_duplex_bus.hpp"
#include "core/board/led_pattern.hpp"
#include "core/usb/cdc_acm.hpp"
#include "core/usb/descriptors.hpp"
#include "core/usb/usb_device.hpp"
#include "hal/board.hpp"
#include "stm32/clock_tim2.hpp"
#include "stm32/dxl_usart1.hpp"
#include "stm32/fault.hpp"
#include "stm32/flash_pages_f1.hpp"
#include "stm32/image_id.hpp"
#include "stm32/regs.hpp"
#include "stm32/system.hpp"
#include "stm32/usb_fs_dcd.hpp"
#include "stm32/watchdog_wwdg.hpp"

namespace uavarm::stm32 {

namespace {

constexpr uint32_t kServoBaud = 1000000u;
constexpr unsigned kLedPin = 9;      // PB9, low = on
constexpr unsigned kButtonPin = 15;  // PC15, high = pressed
constexpr uint64_t kDisconnectUs = 250000u;  // D+ pull-up off at boot (>= 200 ms)
constexpr uint64_t kSpinUs = 20u;    // closer than this, waiting spins instead of WFI
constexpr uint32_t kMaxWaitPasses = 2000000u;  // each pass ends by the 1 ms tick at latest

char g_serial[25] = {};
const char* const g_usb_strings[3] = {"uavarm", "uavarm OpenCM9.04 arm controller", g_serial};

// 10 ms independent watchdog: the reset it causes sets IWDGRSTF, which keeps the ROBOTIS
// bootloader resident. Nothing feeds the IWDG elsewhere, so once started it fires.
void start_bootloader_reset() {
    IwdgRegs& w = iwdg();
    w.KR = 0xCCCCu;  // start (also starts LSI, ~40 kHz)
    w.KR = 0x5555u;  // unlock PR/RLR
    w.PR = 0;        // /4: 10 kHz
    w.RLR = 100u;    // 10 ms
    for (uint32_t i = 0; i < 100000u && w.SR != 0; ++i) {
        // PR/RLR reach the LSI domain within a few LSI cycles.
    }
    w.KR = 0xAAAAu;  // reload with the new value
}

void make_serial_string(char* out) {
    static const char kHex[] = "0123456789ABCDEF";
    const volatile uint8_t* id = reinterpret_cast<const volatile uint8_t*>(kUniqueIdBase);
    for (int i = 0; i < 12; ++i) {
        out[2 * i] = kHex[id[i] >> 4];
        out[2 * i + 1] = kHex[id[i] & 0xF];
    }
    out[24] = '\0';
}

class Opencm904Board final : public hal::Board {
public:
    Opencm904Board()
        : bus_(port_, clock_, kServoBaud),
          cdc_(dcd_),
          usb_(dcd_, usb::cdc_descriptors(g_usb_strings, 3), cdc_),
          store_(flash_) {}

    void init();

    hal::Clock& clock() override { return clock_; }
    hal::HostLink& host_link() override { return cdc_; }
    hal::ServoBus& servo_bus() override { return bus_; }
    hal::ParamStore& param_store() override { return store_; }
    hal::Watchdog& watchdog() override { return dog_; }
    hal::BootInfo boot_info() const override { return boot_; }
    uint32_t build_id() const override { return image_build_id(); }
    void set_led_mode(uint8_t mode) override { led_mode_ = mode; }
    // Held now, or pressed (debounced) at any time since the last call: a short press
    // between two polls still counts.
    bool stop_button_pressed() override {
        const bool latched = press_latched_;
        press_latched_ = false;
        return latched || button_.pressed();
    }
    void wait_until_us(uint64_t t_us) override;
    [[noreturn]] void enter_bootloader() override;

    // Interrupt glue.
    void on_systick();
    // Main loop: what the USB interrupt queued (bounded per call).
    void service_usb() {
        if (usb_ok_) usb_.task();
    }
    Tim2Clock& tim2_clock() { return clock_; }
    DxlUsart1& dxl_port() { return port_; }
    UsbFsDcd& usb_dcd() { return dcd_; }

private:
    Tim2Clock clock_;
    DxlUsart1 port_;
    board::HalfDuplexBus bus_;
    UsbFsDcd dcd_;
    usb::CdcAcm cdc_;
    usb::UsbDevice usb_;
    FlashPagesF1 flash_;
    board::AbParamStore store_;
    WwdgWatchdog dog_;
    board::Debouncer button_{20};
    volatile uint8_t led_mode_ = hal::kLedBooting;
    volatile bool press_latched_ = false;
    hal::BootInfo boot_;
    bool usb_ok_ = false;
};

void Opencm904Board::init() {
    // Drop off the bus first: the host forgets the bootloader's device and, once we pull
    // D+ up again, enumerates ours.
    UsbFsDcd::pullup_pin_init();

    boot_.reset_cause = take_reset_cause();
    board::fault_record_take(fault_ram(), boot_);
    // The loop watchdog: its reset (WWDGRSTF), or its early warning's record (which reset
    // the chip by software a count before the WWDG would have).
    if (boot_.watchdog_reset) boot_.reset_cause = kResetWindowWatchdog;
    if (boot_.reset_cause == kResetWindowWatchdog) boot_.watchdog_reset = true;
    undo_bootloader_state();
    usb_ok_ = clock_init_72mhz();
    if (!usb_ok_ && boot_.fault_type == board::kFaultNone) boot_.fault_type = board::kFaultClock;
    fault_traps_enable();
    const uint32_t hz = core_clock_hz();

    rcc().APB2ENR = rcc().APB2ENR | rcc_bits::kApb2GpioB | rcc_bits::kApb2GpioC;
    dsb();
    gpiob().BSRR = 1u << kLedPin;  // off
    gpio_config(gpiob(), kLedPin, gpio_mode::kOutPp2MHz);
    gpioc().BRR = 1u << kButtonPin;  // ODR 0 selects the pull-down
    gpio_config(gpioc(), kButtonPin, gpio_mode::kInPull);

    clock_.init(hz);
    const uint64_t t_disconnected = clock_.now_us();
    port_.init(hz, kServoBaud, &bus_);

    make_serial_string(g_serial);
    cdc_.set_bootloader_hook([](void*) { start_bootloader_reset(); }, nullptr);
    if (usb_ok_) dcd_.init(&usb_.events());

    asm volatile("cpsie i" ::: "memory");

    // Hold the pull-up off long enough for every host to see the disconnect.
    for (uint32_t i = 0; i < kMaxWaitPasses && clock_.now_us() < t_disconnected + kDisconnectUs;
         ++i) {
        service_usb();
        asm volatile("wfi");
    }
    if (usb_ok_) usb_.start();
}

void Opencm904Board::on_systick() {
    clock_.on_systick();
    const bool was = button_.pressed();
    button_.sample((gpioc().IDR & (1u << kButtonPin)) != 0);
    if (!was && button_.pressed()) press_latched_ = true;
    const bool on = board::led_on(led_mode_, clock_.ms());
    if (on) {
        gpiob().BRR = 1u << kLedPin;
    } else {
        gpiob().BSRR = 1u << kLedPin;
    }
}

void Opencm904Board::wait_until_us(uint64_t t_us) {
    for (uint32_t pass = 0; pass < kMaxWaitPasses; ++pass) {
        service_usb();  // host bytes reach the receive ring here
        const uint64_t now = clock_.now_us();
        if (now >= t_us) return;
        if (cdc_.rx_available() > 0 || bus_.rx_available() > 0) return;
        const uint64_t left = t_us - now;
        if (left <= kSpinUs) continue;
        if (left < 60000u) clock_.arm_wakeup(t_us);
        // Check and sleep with interrupts masked: an interrupt after the check still wakes
        // the WFI (it is pending), and runs right after the unmask.
        asm volatile("cpsid i" ::: "memory");
        if (!usb_.events_pending() && cdc_.rx_available() == 0 && bus_.rx_available() == 0)
            asm volatile("wfi");
        asm volatile("cpsie i" ::: "memory");
    }
}

void Opencm904Board::enter_bootloader() {
    start_bootloader_reset();
    for (;;) {
        // USB keeps running for the last status packets until the IWDG resets (~10 ms).
        dog_.feed();
        service_usb();
        asm volatile("cpsid i" ::: "memory");
        if (!usb_.events_pending()) asm volatile("wfi");
        asm volatile("cpsie i" ::: "memory");
    }
}

Opencm904Board g_board;
bool g_initialised = false;

}  // namespace
}  // namespace uavarm::stm32

namespace uavarm::hal {

Board& board_init(int /*argc*/, char** /*argv*/) {
    if (!stm32::g_initialised) {
        stm32::g_initialised = true;
        stm32::g_board.init();
    }
    return stm32::g_board;
}

}  // namespace uavarm::hal

extern "C" {
void SysTick_Handler() { uavarm::stm32::g_board.on_systick(); }
void TIM2_IRQHandler() { uavarm::stm32::g_board.tim2_clock().on_tim2_irq(); }
void USART1_IRQHandler() { uavarm::stm32::g_board.dxl_port().on_usart_irq(); }
void DMA1_Channel4_IRQHandler() { uavarm::stm32::g_board.dxl_port().on_dma_irq(); }
void USB_LP_CAN1_RX0_IRQHandler() { uavarm::stm32::g_board.usb_dcd().on_irq(); }
}
