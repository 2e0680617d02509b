// Start-up of the OpenCM 9.04 application: vector table, reset handler, fault handlers.
//
// The ROBOTIS bootloader jumps to the reset vector at 0x08003004 WITHOUT loading the stack
// pointer or moving VTOR, and with its own interrupts (USB, TIM2, SysTick) still enabled: the
// reset handler masks interrupts, loads MSP, selects MSP as the stack, and sets VTOR before
// anything else. board_init() then undoes the rest (firmware/stm32/system.cpp).
#include <cstdint>

#include "core/board/fault_record.hpp"
#include "stm32/fault.hpp"
#include "stm32/regs.hpp"

extern "C" {
extern uint32_t _estack, _sidata, _sdata, _edata, _sbss, _ebss;
extern void (*__init_array_start[])();
extern void (*__init_array_end[])();
int main();
void Reset_Handler();
[[noreturn]] void reset_continue();
void NMI_Handler();
void HardFault_Handler();
void MemManage_Handler();
void BusFault_Handler();
void UsageFault_Handler();
void Unexpected_Handler();
void WWDG_IRQHandler();
// A pure virtual call means a broken object: record it like an unexpected interrupt.
void __cxa_pure_virtual() { fault_capture(nullptr, uavarm::board::kFaultUnexpectedIrq); }

// Handlers the drivers define; any other interrupt is unexpected (recorded, then reset).
#define UAVARM_WEAK_HANDLER(name) \
    void name() noexcept __attribute__((weak, alias("Unexpected_Handler")))
UAVARM_WEAK_HANDLER(SVC_Handler);
UAVARM_WEAK_HANDLER(DebugMon_Handler);
UAVARM_WEAK_HANDLER(PendSV_Handler);
UAVARM_WEAK_HANDLER(SysTick_Handler);
UAVARM_WEAK_HANDLER(PVD_IRQHandler);
UAVARM_WEAK_HANDLER(TAMPER_IRQHandler);
UAVARM_WEAK_HANDLER(RTC_IRQHandler);
UAVARM_WEAK_HANDLER(FLASH_IRQHandler);
UAVARM_WEAK_HANDLER(RCC_IRQHandler);
UAVARM_WEAK_HANDLER(EXTI0_IRQHandler);
UAVARM_WEAK_HANDLER(EXTI1_IRQHandler);
UAVARM_WEAK_HANDLER(EXTI2_IRQHandler);
UAVARM_WEAK_HANDLER(EXTI3_IRQHandler);
UAVARM_WEAK_HANDLER(EXTI4_IRQHandler);
UAVARM_WEAK_HANDLER(DMA1_Channel1_IRQHandler);
UAVARM_WEAK_HANDLER(DMA1_Channel2_IRQHandler);
UAVARM_WEAK_HANDLER(DMA1_Channel3_IRQHandler);
UAVARM_WEAK_HANDLER(DMA1_Channel4_IRQHandler);
UAVARM_WEAK_HANDLER(DMA1_Channel5_IRQHandler);
UAVARM_WEAK_HANDLER(DMA1_Channel6_IRQHandler);
UAVARM_WEAK_HANDLER(DMA1_Channel7_IRQHandler);
UAVARM_WEAK_HANDLER(ADC1_2_IRQHandler);
UAVARM_WEAK_HANDLER(USB_HP_CAN1_TX_IRQHandler);
UAVARM_WEAK_HANDLER(USB_LP_CAN1_RX0_IRQHandler);
UAVARM_WEAK_HANDLER(CAN1_RX1_IRQHandler);
UAVARM_WEAK_HANDLER(CAN1_SCE_IRQHandler);
UAVARM_WEAK_HANDLER(EXTI9_5_IRQHandler);
UAVARM_WEAK_HANDLER(TIM1_BRK_IRQHandler);
UAVARM_WEAK_HANDLER(TIM1_UP_IRQHandler);
UAVARM_WEAK_HANDLER(TIM1_TRG_COM_IRQHandler);
UAVARM_WEAK_HANDLER(TIM1_CC_IRQHandler);
UAVARM_WEAK_HANDLER(TIM2_IRQHandler);
UAVARM_WEAK_HANDLER(TIM3_IRQHandler);
UAVARM_WEAK_HANDLER(TIM4_IRQHandler);
UAVARM_WEAK_HANDLER(I2C1_EV_IRQHandler);
UAVARM_WEAK_HANDLER(I2C1_ER_IRQHandler);
UAVARM_WEAK_HANDLER(I2C2_EV_IRQHandler);
UAVARM_WEAK_HANDLER(I2C2_ER_IRQHandler);
UAVARM_WEAK_HANDLER(SPI1_IRQHandler);
UAVARM_WEAK_HANDLER(SPI2_IRQHandler);
UAVARM_WEAK_HANDLER(USART1_IRQHandler);
UAVARM_WEAK_HANDLER(USART2_IRQHandler);
UAVARM_WEAK_HANDLER(USART3_IRQHandler);
UAVARM_WEAK_HANDLER(EXTI15_10_IRQHandler);
UAVARM_WEAK_HANDLER(RTCAlarm_IRQHandler);
UAVARM_WEAK_HANDLER(USBWakeUp_IRQHandler);
#undef UAVARM_WEAK_HANDLER
}

extern "C" __attribute__((naked, noreturn)) void Reset_Handler() {
    asm volatile(
        "cpsid i\n"           // the bootloader's interrupts must not run on our vectors
        "ldr r0, =_estack\n"
        "msr msp, r0\n"
        "movs r0, #0\n"
        "msr control, r0\n"   // privileged, MSP in thread mode
        "isb\n"
        "b reset_continue\n");
}

using Vector = void (*)();
extern const Vector kVectorTable[16 + uavarm::stm32::kIrqCount];

extern "C" void reset_continue() {
    uavarm::stm32::scb().VTOR = reinterpret_cast<uintptr_t>(&kVectorTable[0]);
    uavarm::stm32::dsb();
    for (uint32_t *src = &_sidata, *dst = &_sdata; dst < &_edata;) *dst++ = *src++;
    for (uint32_t* dst = &_sbss; dst < &_ebss;) *dst++ = 0u;
    for (auto* fn = __init_array_start; fn < __init_array_end; ++fn) (*fn)();
    main();
    uavarm::stm32::system_reset();  // main never returns; if it does, start over
}

// Fault entry: pick the stack the exception frame was pushed on (EXC_RETURN bit 2), pass it
// with the fault type to fault_capture(). Naked functions may hold only basic asm, so the
// type is pasted in as a literal (checked against board::FaultType below).
#define UAVARM_FAULT_ENTRY(type_literal) \
    asm volatile(                        \
        "tst lr, #4\n"                   \
        "ite eq\n"                       \
        "mrseq r0, msp\n"                \
        "mrsne r0, psp\n"                \
        "movs r1, #" #type_literal "\n"  \
        "b fault_capture\n")

static_assert(uavarm::board::kFaultHard == 1 && uavarm::board::kFaultMemManage == 2 &&
                  uavarm::board::kFaultBus == 3 && uavarm::board::kFaultUsage == 4 &&
                  uavarm::board::kFaultNmi == 5 && uavarm::board::kFaultUnexpectedIrq == 6 &&
                  uavarm::board::kFaultWatchdog == 8,
              "fault entry literals");

extern "C" __attribute__((naked)) void NMI_Handler() { UAVARM_FAULT_ENTRY(5); }
extern "C" __attribute__((naked)) void HardFault_Handler() { UAVARM_FAULT_ENTRY(1); }
extern "C" __attribute__((naked)) void MemManage_Handler() { UAVARM_FAULT_ENTRY(2); }
extern "C" __attribute__((naked)) void BusFault_Handler() { UAVARM_FAULT_ENTRY(3); }
extern "C" __attribute__((naked)) void UsageFault_Handler() { UAVARM_FAULT_ENTRY(4); }
extern "C" __attribute__((naked)) void Unexpected_Handler() { UAVARM_FAULT_ENTRY(6); }
// The loop watchdog's early warning (stm32/watchdog_wwdg.hpp): record where the loop was
// (the stacked PC of whatever the interrupt preempted) and reset now, 0.9 ms early.
extern "C" __attribute__((naked)) void WWDG_IRQHandler() { UAVARM_FAULT_ENTRY(8); }
#undef UAVARM_FAULT_ENTRY

// Cortex-M3 system exceptions, then the 43 STM32F103 medium-density interrupts (RM0008).
__attribute__((section(".isr_vector"), used))
const Vector kVectorTable[16 + uavarm::stm32::kIrqCount] = {
    reinterpret_cast<Vector>(&_estack),
    Reset_Handler,
    NMI_Handler,
    HardFault_Handler,
    MemManage_Handler,
    BusFault_Handler,
    UsageFault_Handler,
    nullptr, nullptr, nullptr, nullptr,  // reserved
    SVC_Handler,
    DebugMon_Handler,
    nullptr,  // reserved
    PendSV_Handler,
    SysTick_Handler,
    WWDG_IRQHandler,             // 0
    PVD_IRQHandler,
    TAMPER_IRQHandler,
    RTC_IRQHandler,
    FLASH_IRQHandler,
    RCC_IRQHandler,              // 5
    EXTI0_IRQHandler,
    EXTI1_IRQHandler,
    EXTI2_IRQHandler,
    EXTI3_IRQHandler,
    EXTI4_IRQHandler,            // 10
    DMA1_Channel1_IRQHandler,
    DMA1_Channel2_IRQHandler,
    DMA1_Channel3_IRQHandler,
    DMA1_Channel4_IRQHandler,    // 14: USART1 TX
    DMA1_Channel5_IRQHandler,
    DMA1_Channel6_IRQHandler,
    DMA1_Channel7_IRQHandler,
    ADC1_2_IRQHandler,
    USB_HP_CAN1_TX_IRQHandler,
    USB_LP_CAN1_RX0_IRQHandler,  // 20: USB
    CAN1_RX1_IRQHandler,
    CAN1_SCE_IRQHandler,
    EXTI9_5_IRQHandler,
    TIM1_BRK_IRQHandler,
    TIM1_UP_IRQHandler,          // 25
    TIM1_TRG_COM_IRQHandler,
    TIM1_CC_IRQHandler,
    TIM2_IRQHandler,             // 28: microsecond clock
    TIM3_IRQHandler,
    TIM4_IRQHandler,             // 30
    I2C1_EV_IRQHandler,
    I2C1_ER_IRQHandler,
    I2C2_EV_IRQHandler,
    I2C2_ER_IRQHandler,
    SPI1_IRQHandler,             // 35
    SPI2_IRQHandler,
    USART1_IRQHandler,           // 37: Dynamixel bus
    USART2_IRQHandler,
    USART3_IRQHandler,
    EXTI15_10_IRQHandler,        // 40
    RTCAlarm_IRQHandler,
    USBWakeUp_IRQHandler,        // 42
};
