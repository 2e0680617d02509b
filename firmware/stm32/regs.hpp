// STM32F103 (medium density) and Cortex-M3 registers used by the OpenCM 9.04 board code.
// Our own minimal definitions from RM0008 and the Cortex-M3 TRM (no vendor headers offline):
// only what firmware/stm32 touches, as structs of volatile words at the documented bases.
#pragma once
#include <cstdint>

namespace uavarm::stm32 {

using reg32 = volatile uint32_t;

template <typename T>
inline T& periph(uintptr_t base) {
    return *reinterpret_cast<T*>(base);
}

// ---------------------------------------------------------------- RCC (0x40021000)
struct RccRegs {
    reg32 CR, CFGR, CIR, APB2RSTR, APB1RSTR, AHBENR, APB2ENR, APB1ENR, BDCR, CSR;
};
inline RccRegs& rcc() { return periph<RccRegs>(0x40021000u); }
namespace rcc_bits {
constexpr uint32_t kCrHsiOn = 1u << 0, kCrHsiRdy = 1u << 1, kCrHseOn = 1u << 16,
                   kCrHseRdy = 1u << 17, kCrHseByp = 1u << 18, kCrCssOn = 1u << 19,
                   kCrPllOn = 1u << 24, kCrPllRdy = 1u << 25;
constexpr uint32_t kCfgrSwMask = 3u << 0, kCfgrSwHsi = 0u, kCfgrSwPll = 2u << 0;
constexpr uint32_t kCfgrSwsMask = 3u << 2, kCfgrSwsHsi = 0u, kCfgrSwsPll = 2u << 2;
constexpr uint32_t kCfgrPpre1Div2 = 4u << 8;     // APB1 = HCLK / 2
constexpr uint32_t kCfgrAdcpreDiv6 = 2u << 14;   // ADC clock <= 14 MHz
constexpr uint32_t kCfgrPllSrcHse = 1u << 16;    // PLL input = HSE (PLLXTPRE 0: not halved)
constexpr uint32_t kCfgrPllMul9 = 7u << 18;      // 0b0111 = x9
constexpr uint32_t kCfgrPllMul16 = 14u << 18;    // 0b1110 = x16 (HSI/2 fallback)
// USBPRE (bit 22) = 0: USB clock = PLL / 1.5 (72 MHz -> 48 MHz).
constexpr uint32_t kApb2Afio = 1u << 0, kApb2GpioA = 1u << 2, kApb2GpioB = 1u << 3,
                   kApb2GpioC = 1u << 4, kApb2Usart1 = 1u << 14;
constexpr uint32_t kApb1Tim2 = 1u << 0, kApb1Wwdg = 1u << 11, kApb1Usart2 = 1u << 17,
                   kApb1Usb = 1u << 23;
constexpr uint32_t kAhbDma1 = 1u << 0;
constexpr uint32_t kCsrLsiOn = 1u << 0, kCsrRmvf = 1u << 24, kCsrPinRst = 1u << 26,
                   kCsrPorRst = 1u << 27, kCsrSftRst = 1u << 28, kCsrIwdgRst = 1u << 29,
                   kCsrWwdgRst = 1u << 30, kCsrLpwrRst = 1u << 31;
}  // namespace rcc_bits

// ---------------------------------------------------------------- FLASH (0x40022000)
struct FlashRegs {
    reg32 ACR, KEYR, OPTKEYR, SR, CR, AR, RESERVED, OBR, WRPR;
};
inline FlashRegs& flash() { return periph<FlashRegs>(0x40022000u); }
namespace flash_bits {
constexpr uint32_t kAcrLatency2 = 2u << 0, kAcrPrftbe = 1u << 4;
constexpr uint32_t kKey1 = 0x45670123u, kKey2 = 0xCDEF89ABu;
constexpr uint32_t kSrBsy = 1u << 0, kSrPgErr = 1u << 2, kSrWrPrtErr = 1u << 4,
                   kSrEop = 1u << 5;  // PGERR/WRPRTERR/EOP: write 1 to clear
constexpr uint32_t kCrPg = 1u << 0, kCrPer = 1u << 1, kCrStrt = 1u << 6, kCrLock = 1u << 7;
}  // namespace flash_bits

// ---------------------------------------------------------------- GPIO, AFIO
struct GpioRegs {
    reg32 CRL, CRH, IDR, ODR, BSRR, BRR, LCKR;
};
inline GpioRegs& gpioa() { return periph<GpioRegs>(0x40010800u); }
inline GpioRegs& gpiob() { return periph<GpioRegs>(0x40010C00u); }
inline GpioRegs& gpioc() { return periph<GpioRegs>(0x40011000u); }
namespace gpio_mode {
// 4-bit CNF[1:0]:MODE[1:0] per pin in CRL (pins 0-7) / CRH (pins 8-15).
constexpr uint32_t kInAnalog = 0x0, kInFloating = 0x4, kInPull = 0x8;  // pull dir = ODR bit
constexpr uint32_t kOutPp2MHz = 0x2, kOutPp10MHz = 0x1, kAfPp50MHz = 0xB;
}  // namespace gpio_mode
// Sets the 4-bit mode of one pin (0-15).
inline void gpio_config(GpioRegs& port, unsigned pin, uint32_t mode) {
    reg32& cr = pin < 8 ? port.CRL : port.CRH;
    const unsigned shift = (pin & 7u) * 4u;
    cr = (cr & ~(0xFu << shift)) | (mode << shift);
}

struct AfioRegs {
    reg32 EVCR, MAPR, EXTICR[4], RESERVED, MAPR2;
};
inline AfioRegs& afio() { return periph<AfioRegs>(0x40010000u); }
constexpr uint32_t kMaprUsart1Remap = 1u << 2;  // USART1 on PB6 (TX) / PB7 (RX)

// ---------------------------------------------------------------- USART
struct UsartRegs {
    reg32 SR, DR, BRR, CR1, CR2, CR3, GTPR;
};
inline UsartRegs& usart1() { return periph<UsartRegs>(0x40013800u); }
namespace usart_bits {
constexpr uint32_t kSrPe = 1u << 0, kSrFe = 1u << 1, kSrNe = 1u << 2, kSrOre = 1u << 3,
                   kSrRxne = 1u << 5, kSrTc = 1u << 6, kSrTxe = 1u << 7;
constexpr uint32_t kCr1Re = 1u << 2, kCr1Te = 1u << 3, kCr1RxneIe = 1u << 5,
                   kCr1TcIe = 1u << 6, kCr1Ue = 1u << 13;
constexpr uint32_t kCr3Dmat = 1u << 7;
}  // namespace usart_bits

// ---------------------------------------------------------------- DMA1 (0x40020000)
struct DmaChannel {
    reg32 CCR, CNDTR, CPAR, CMAR, RESERVED;
};
struct DmaRegs {
    reg32 ISR, IFCR;
    DmaChannel CH[7];  // CH[0] is channel 1
};
inline DmaRegs& dma1() { return periph<DmaRegs>(0x40020000u); }
namespace dma_bits {
constexpr uint32_t kCcrEn = 1u << 0, kCcrTcIe = 1u << 1, kCcrTeIe = 1u << 3,
                   kCcrDirMemToPeriph = 1u << 4, kCcrMinc = 1u << 7, kCcrPlMedium = 1u << 12;
// Flags of channel c (1-based): GIF, TCIF, HTIF, TEIF at bits 4(c-1) + 0..3.
constexpr uint32_t gif(unsigned c) { return 1u << (4u * (c - 1u)); }
constexpr uint32_t tcif(unsigned c) { return 2u << (4u * (c - 1u)); }
constexpr uint32_t teif(unsigned c) { return 8u << (4u * (c - 1u)); }
constexpr uint32_t all(unsigned c) { return 0xFu << (4u * (c - 1u)); }
}  // namespace dma_bits

// ---------------------------------------------------------------- TIM2 (0x40000000)
struct TimRegs {
    reg32 CR1, CR2, SMCR, DIER, SR, EGR, CCMR1, CCMR2, CCER, CNT, PSC, ARR, RCR, CCR1, CCR2,
        CCR3, CCR4, BDTR, DCR, DMAR;
};
inline TimRegs& tim2() { return periph<TimRegs>(0x40000000u); }
namespace tim_bits {
constexpr uint32_t kCr1Cen = 1u << 0, kCr1Urs = 1u << 2;
constexpr uint32_t kUif = 1u << 0, kCc1if = 1u << 1;  // SR flags (write 0 to clear)
constexpr uint32_t kUie = 1u << 0, kCc1ie = 1u << 1;  // DIER
constexpr uint32_t kEgrUg = 1u << 0;
}  // namespace tim_bits

// ---------------------------------------------------------------- IWDG (0x40003000)
struct IwdgRegs {
    reg32 KR, PR, RLR, SR;
};
inline IwdgRegs& iwdg() { return periph<IwdgRegs>(0x40003000u); }

// ---------------------------------------------------------------- WWDG (0x40002C00)
// RM0008 19: a 7-bit down-counter clocked by PCLK1 / 4096 / 2^WDGTB; it resets the chip when
// it passes from 0x40 to 0x3F (T6 cleared), and when it is reloaded above the window W.
// EWI raises the WWDG interrupt (IRQ 0) at 0x40, one count before the reset.
struct WwdgRegs {
    reg32 CR, CFR, SR;
};
inline WwdgRegs& wwdg() { return periph<WwdgRegs>(0x40002C00u); }
namespace wwdg_bits {
constexpr uint32_t kCrWdga = 1u << 7;            // activation; cleared only by a reset
constexpr uint32_t kCounterMask = 0x7Fu;         // T[6:0]
constexpr uint32_t kCfrWindowMask = 0x7Fu;       // W[6:0]
constexpr uint32_t kCfrWdgtbShift = 7;           // WDGTB[1:0]: prescaler 2^WDGTB
constexpr uint32_t kCfrEwi = 1u << 9;            // early wakeup interrupt
constexpr uint32_t kSrEwif = 1u << 0;
}  // namespace wwdg_bits

// ---------------------------------------------------------------- USB FS device
struct UsbRegs {
    reg32 EPR[8];
    reg32 RESERVED[8];
    reg32 CNTR, ISTR, FNR, DADDR, BTABLE;
};
inline UsbRegs& usb() { return periph<UsbRegs>(0x40005C00u); }
// Packet memory: 512 bytes seen by the USB as 16-bit words; the CPU reaches word at USB
// address a (even) at 0x40006000 + 2a, i.e. one 16-bit word per 32-bit slot.
constexpr uintptr_t kPmaBase = 0x40006000u;
inline volatile uint32_t& pma_word(uint16_t usb_addr) {
    return *reinterpret_cast<volatile uint32_t*>(kPmaBase + 2u * usb_addr);
}
namespace usb_bits {
constexpr uint32_t kCntrFres = 1u << 0, kCntrPdwn = 1u << 1, kCntrFsusp = 1u << 3,
                   kCntrWkupM = 1u << 12, kCntrSuspM = 1u << 11, kCntrResetM = 1u << 10,
                   kCntrCtrM = 1u << 15;
constexpr uint32_t kIstrEpId = 0xFu, kIstrSof = 1u << 9, kIstrEsof = 1u << 8,
                   kIstrReset = 1u << 10, kIstrSusp = 1u << 11, kIstrWkup = 1u << 12,
                   kIstrErr = 1u << 13, kIstrPmaOvr = 1u << 14, kIstrCtr = 1u << 15;
constexpr uint32_t kDaddrEf = 1u << 7;
// EPnR bit values and the PMA layout: core/usb/fsdev.hpp (host-tested).
}  // namespace usb_bits

// ---------------------------------------------------------------- Cortex-M3 core
struct ScbRegs {
    reg32 CPUID, ICSR, VTOR, AIRCR, SCR, CCR;
    volatile uint8_t SHP[12];  // system handler priorities, exceptions 4..15
    reg32 SHCSR, CFSR, HFSR, DFSR, MMFAR, BFAR, AFSR;
};
inline ScbRegs& scb() { return periph<ScbRegs>(0xE000ED00u); }
namespace scb_bits {
constexpr uint32_t kIcsrPendStClr = 1u << 25;
constexpr uint32_t kAircrVectKey = 0x05FAu << 16, kAircrSysResetReq = 1u << 2;
constexpr uint32_t kShcsrMemFaultEna = 1u << 16, kShcsrBusFaultEna = 1u << 17,
                   kShcsrUsgFaultEna = 1u << 18;
constexpr uint32_t kCcrDiv0Trp = 1u << 4;
}  // namespace scb_bits

struct SysTickRegs {
    reg32 CTRL, LOAD, VAL, CALIB;
};
inline SysTickRegs& systick() { return periph<SysTickRegs>(0xE000E010u); }
namespace systick_bits {
constexpr uint32_t kEnable = 1u << 0, kTickInt = 1u << 1, kClkCpu = 1u << 2;
}

struct NvicRegs {
    reg32 ISER[8];
    reg32 RESERVED0[24];
    reg32 ICER[8];
    reg32 RESERVED1[24];
    reg32 ISPR[8];
    reg32 RESERVED2[24];
    reg32 ICPR[8];
    reg32 RESERVED3[24];
    reg32 IABR[8];
    reg32 RESERVED4[56];
    volatile uint8_t IP[240];
};
inline NvicRegs& nvic() { return periph<NvicRegs>(0xE000E100u); }

// Interrupt numbers (RM0008 vector table, medium density).
enum Irq : unsigned {
    kIrqWwdg = 0,
    kIrqDma1Ch4 = 14,
    kIrqUsbHp = 19,
    kIrqUsbLp = 20,
    kIrqTim2 = 28,
    kIrqUsart1 = 37,
    kIrqUsart2 = 38,
    kIrqUsbWakeup = 42,
    kIrqCount = 43,
};

inline void nvic_enable(unsigned irq) { nvic().ISER[irq >> 5] = 1u << (irq & 31u); }
inline void nvic_disable(unsigned irq) { nvic().ICER[irq >> 5] = 1u << (irq & 31u); }
// priority: 0 (highest) .. 15; the F103 implements the upper 4 bits.
inline void nvic_priority(unsigned irq, unsigned priority) {
    nvic().IP[irq] = static_cast<uint8_t>(priority << 4);
}

// Unique device ID (96 bits).
constexpr uintptr_t kUniqueIdBase = 0x1FFFF7E8u;

inline void dsb() { asm volatile("dsb" ::: "memory"); }
inline void isb() { asm volatile("isb" ::: "memory"); }
inline uint32_t irq_save() {
    uint32_t primask;
    asm volatile("mrs %0, primask\n cpsid i" : "=r"(primask)::"memory");
    return primask;
}
inline void irq_restore(uint32_t primask) {
    asm volatile("msr primask, %0" ::"r"(primask) : "memory");
}

// Interrupts off for the scope (restores the previous state, so it nests).
class IrqLock {
public:
    IrqLock() : saved_(irq_save()) {}
    ~IrqLock() { irq_restore(saved_); }
    IrqLock(const IrqLock&) = delete;
    IrqLock& operator=(const IrqLock&) = delete;

private:
    uint32_t saved_;
};

}  // namespace uavarm::stm32

// Layout checks against the RM0008 / Cortex-M3 register offsets.
#include <cstddef>
namespace uavarm::stm32 {
static_assert(offsetof(RccRegs, CSR) == 0x24, "RCC_CSR");
static_assert(offsetof(WwdgRegs, SR) == 0x08, "WWDG_SR");
static_assert(offsetof(FlashRegs, OBR) == 0x1C, "FLASH_OBR");
static_assert(offsetof(AfioRegs, MAPR2) == 0x1C, "AFIO_MAPR2");
static_assert(offsetof(UsartRegs, GTPR) == 0x18, "USART_GTPR");
static_assert(offsetof(DmaRegs, CH) + 3 * sizeof(DmaChannel) == 0x44, "DMA_CCR4");
static_assert(offsetof(TimRegs, CNT) == 0x24 && offsetof(TimRegs, CCR1) == 0x34, "TIM2");
static_assert(offsetof(UsbRegs, CNTR) == 0x40 && offsetof(UsbRegs, BTABLE) == 0x50, "USB");
static_assert(offsetof(ScbRegs, SHCSR) == 0x24 && offsetof(ScbRegs, BFAR) == 0x38, "SCB");
static_assert(offsetof(NvicRegs, ICER) == 0x80 && offsetof(NvicRegs, IP) == 0x300, "NVIC");
}  // namespace uavarm::stm32
