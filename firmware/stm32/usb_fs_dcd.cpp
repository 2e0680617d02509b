#include "stm32/usb_fs_dcd.hpp"

#include "core/usb/fsdev.hpp"
#include "stm32/regs.hpp"

namespace uavarm::stm32 {

namespace {
using namespace usb_bits;
namespace fsdev = usb::fsdev;

constexpr unsigned kPullupPin = 13;  // PC13
using fsdev::bt_addr_rx;
using fsdev::bt_addr_tx;
using fsdev::bt_count_rx;
using fsdev::bt_count_tx;
using fsdev::kEndpoints;
constexpr uint16_t kBtable = fsdev::kBtable;
constexpr uint16_t rx_addr(unsigned n) { return fsdev::rx_buf(n); }
constexpr uint16_t tx_addr(unsigned n) { return fsdev::tx_buf(n); }

uint16_t epr(unsigned n) { return static_cast<uint16_t>(usb().EPR[n]); }
void set_stat_rx(unsigned n, uint16_t stat) { usb().EPR[n] = fsdev::set_stat_rx(epr(n), stat); }
void set_stat_tx(unsigned n, uint16_t stat) { usb().EPR[n] = fsdev::set_stat_tx(epr(n), stat); }

uint16_t type_bits(usb::EpType t) {
    switch (t) {
        case usb::EpType::kControl: return fsdev::kTypeControl;
        case usb::EpType::kIsochronous: return fsdev::kTypeIso;
        case usb::EpType::kInterrupt: return fsdev::kTypeInterrupt;
        case usb::EpType::kBulk:
        default: return fsdev::kTypeBulk;
    }
}

volatile uint32_t* pma_slots() { return reinterpret_cast<volatile uint32_t*>(kPmaBase); }
void pma_write(uint16_t addr, const uint8_t* data, uint16_t len) {
    fsdev::pma_write(pma_slots(), addr, data, len);
}
void pma_read(uint16_t addr, uint8_t* out, uint16_t len) {
    fsdev::pma_read(static_cast<const volatile uint32_t*>(pma_slots()), addr, out, len);
}
}  // namespace

void UsbFsDcd::pullup_pin_init() {
    rcc().APB2ENR = rcc().APB2ENR | rcc_bits::kApb2GpioC;
    dsb();
    gpioc().BSRR = 1u << kPullupPin;  // high = P-FET off = disconnected
    gpio_config(gpioc(), kPullupPin, gpio_mode::kOutPp2MHz);
}

void UsbFsDcd::init(usb::DcdEventQueue* events) {
    events_ = events;
    rcc().APB1ENR = rcc().APB1ENR | rcc_bits::kApb1Usb;
    dsb();
    // Power up the transceiver while held in reset, wait t_STARTUP (1 us), release reset.
    usb().CNTR = kCntrFres;
    for (volatile int i = 0; i < 200; ++i) {
    }
    usb().CNTR = 0;
    usb().ISTR = 0;
    usb().BTABLE = kBtable;
    usb().DADDR = 0;
    usb().CNTR = kCntrCtrM | kCntrResetM | kCntrSuspM | kCntrWkupM;
    nvic_priority(kIrqUsbLp, 4);
    nvic_enable(kIrqUsbLp);
}

void UsbFsDcd::connect(bool on) {
    gpioc().BSRR = on ? (1u << (kPullupPin + 16u)) : (1u << kPullupPin);
}

void UsbFsDcd::set_address(uint8_t address) { usb().DADDR = kDaddrEf | (address & 0x7Fu); }

void UsbFsDcd::ep_open(uint8_t ep_addr, usb::EpType type, uint16_t max_packet) {
    const unsigned n = ep_addr & 0x0Fu;
    if (n >= kEndpoints) return;
    const uint16_t size = max_packet > 64 ? 64 : (max_packet < 2 ? 2 : max_packet);
    const bool in = (ep_addr & 0x80u) != 0;
    if (in) {
        pma_word(bt_addr_tx(n)) = tx_addr(n);
        pma_word(bt_count_tx(n)) = 0;
    } else {
        pma_word(bt_addr_rx(n)) = rx_addr(n);
        pma_word(bt_count_rx(n)) = fsdev::rx_block_field(size);
    }
    usb().EPR[n] = fsdev::open(epr(n), n, type_bits(type), in);
}

void UsbFsDcd::ep_close_all() {
    for (unsigned n = 1; n < 8; ++n) usb().EPR[n] = fsdev::close(epr(n));
}

void UsbFsDcd::ep_write(uint8_t ep_addr, const uint8_t* data, uint16_t len) {
    const unsigned n = ep_addr & 0x0Fu;
    if (n >= kEndpoints) return;
    const uint16_t l = len > 64 ? 64 : len;
    if (l > 0 && data != nullptr) pma_write(tx_addr(n), data, l);
    pma_word(bt_count_tx(n)) = l;
    set_stat_tx(n, fsdev::kStatValid);
}

void UsbFsDcd::ep_receive(uint8_t ep_addr) {
    const unsigned n = ep_addr & 0x0Fu;
    if (n >= kEndpoints) return;
    set_stat_rx(n, fsdev::kStatValid);
}

void UsbFsDcd::ep_stall(uint8_t ep_addr, bool stall) {
    const unsigned n = ep_addr & 0x0Fu;
    if (n >= kEndpoints) return;
    const bool in = (ep_addr & 0x80u) != 0;
    if (stall) {
        if (in) {
            set_stat_tx(n, fsdev::kStatStall);
        } else {
            set_stat_rx(n, fsdev::kStatStall);
        }
        return;
    }
    // Endpoint 0's toggles belong to the control transfer; others restart at DATA0.
    if (in) {
        if (n != 0) usb().EPR[n] = fsdev::reset_dtog_tx(epr(n));
        set_stat_tx(n, fsdev::kStatNak);
    } else {
        if (n != 0) usb().EPR[n] = fsdev::reset_dtog_rx(epr(n));
        set_stat_rx(n, fsdev::kStatNak);
    }
}

void UsbFsDcd::on_ctr_rx(unsigned n, uint16_t r) {
    if (n >= kEndpoints) {  // never opened: nothing to hand on
        usb().EPR[n] = fsdev::clear_ctr_rx(epr(n));
        return;
    }
    uint16_t len = static_cast<uint16_t>(pma_word(bt_count_rx(n)) & 0x3FFu);
    if (len > sizeof(rx_buf_[n])) len = sizeof(rx_buf_[n]);
    if ((r & fsdev::kSetup) != 0) {
        uint8_t setup8[8];
        const bool whole = len == 8;
        if (whole) pma_read(rx_addr(n), setup8, 8);
        // Clear before anything else: a SETUP arriving while CTR_RX is still set would be
        // refused by the hardware.
        usb().EPR[n] = fsdev::clear_ctr_rx(epr(n));
        // A new request ends a stall of endpoint 0 (the hardware keeps it): NAK both ways
        // until the core, from the main loop, answers it.
        set_stat_tx(n, fsdev::kStatNak);
        set_stat_rx(n, fsdev::kStatNak);
        if (whole) events_->setup(setup8);
        return;
    }
    // The endpoint NAKs from here until the core re-arms it, so the buffer stays as read.
    pma_read(rx_addr(n), rx_buf_[n], len);
    usb().EPR[n] = fsdev::clear_ctr_rx(epr(n));
    events_->transfer_done(static_cast<uint8_t>(n), rx_buf_[n], len);
}

void UsbFsDcd::int_enable(bool on) {
    if (on) {
        nvic_enable(kIrqUsbLp);
    } else {
        nvic_disable(kIrqUsbLp);
        dsb();
        isb();
    }
}

void UsbFsDcd::on_irq() {
    // Bounded: each pass clears at least one event; the hardware queues at most one
    // completed transfer per endpoint direction.
    for (int pass = 0; pass < 16; ++pass) {
        const uint32_t istr = usb().ISTR;
        if (istr & kIstrCtr) {
            const unsigned n = istr & kIstrEpId;
            const uint16_t r = epr(n);
            if (r & fsdev::kCtrRx) on_ctr_rx(n, r);
            if (r & fsdev::kCtrTx) {
                usb().EPR[n] = fsdev::clear_ctr_tx(epr(n));
                events_->transfer_done(static_cast<uint8_t>(0x80u | n), nullptr, 0);
            }
            continue;
        }
        if (istr & kIstrReset) {
            usb().ISTR = ~kIstrReset & 0xFFFFu;
            usb().BTABLE = kBtable;
            usb().DADDR = kDaddrEf;  // address 0, function enabled
            events_->bus_reset();
            continue;
        }
        if (istr & kIstrSusp) {
            usb().CNTR = usb().CNTR | kCntrFsusp;
            usb().ISTR = ~kIstrSusp & 0xFFFFu;
            events_->suspend();
            continue;
        }
        if (istr & kIstrWkup) {
            usb().CNTR = usb().CNTR & ~kCntrFsusp;
            usb().ISTR = ~kIstrWkup & 0xFFFFu;
            events_->resume();
            continue;
        }
        // Flags we did not unmask (SOF, ESOF, ERR, PMAOVR) are cleared so they cannot pile up.
        usb().ISTR = ~(kIstrSof | kIstrEsof | kIstrErr | kIstrPmaOvr) & 0xFFFFu;
        break;
    }
}

}  // namespace uavarm::stm32
