// The groups of STATUS fault bits the application acts on, each defined once.
#pragma once

#include <cstdint>

#include "core/dxl/servo_manager.hpp"
#include "uavarm_protocol.hpp"

namespace uavarm::app {

// A servo that does not answer or reports a hardware error (either joint): motion is
// refused with SERVO_FAULT, and clearing one of these re-arms the servo manager.
constexpr uint32_t kServoFaults =
    proto::FaultBit::kServo1NoReply | proto::FaultBit::kServo2NoReply |
    proto::FaultBit::kServo1HwError | proto::FaultBit::kServo2HwError;

// A joint measured beyond its limits (with a margin).
constexpr uint32_t kJointLimitFaults =
    proto::FaultBit::kJoint1Limit | proto::FaultBit::kJoint2Limit;

// Faults that stop motion and apply the fault policy when they latch.
constexpr uint32_t kSevereFaults = proto::FaultBit::kHeartbeatTimeout | kServoFaults |
                                   kJointLimitFaults | proto::FaultBit::kTrackingError |
                                   proto::FaultBit::kStopButton;

// Faults that only an event sets (a press, a reset, a parameter load or save): they stay
// active, not just latched, until CLEAR_FAULTS clears them, since no periodic check would
// raise them again.
constexpr uint32_t kEventFaults =
    proto::FaultBit::kStopButton | proto::FaultBit::kCrashReset |
    proto::FaultBit::kWatchdogReset | proto::FaultBit::kParamsDefaulted |
    proto::FaultBit::kParamStoreFailed;

// The servo manager's per-servo flags behind the two servo fault kinds.
constexpr uint32_t kDxlNoReplyFlags = dxl::kFaultNoReply | dxl::kFaultMissing;
constexpr uint32_t kDxlHardwareFlags = dxl::kFaultOverload | dxl::kFaultOverheat |
                                       dxl::kFaultVoltage | dxl::kFaultWrongModel |
                                       dxl::kFaultConfig;

}  // namespace uavarm::app
