// The declarative task table and the scheduler that runs it: rows against the schema's Task
// list, periods from the parameters, the first-period phases, budgets, table order.
#include <cstring>

#include "app/app_rig.hpp"
#include "core/app/scheduler.hpp"
#include "testing.hpp"

using uavarm::app::App;
using uavarm::app::TaskRow;
using uavarm::app::TaskTiming;
using uavarm::testapp::AppRig;
using uavarm::testapp::fresh_rig;
namespace proto = uavarm::proto;

namespace {

size_t row_index(const char* name) {
    for (size_t i = 0; i < App::kTaskRows; ++i)
        if (std::strcmp(App::kTaskTable[i].name, name) == 0) return i;
    return App::kTaskRows;
}

// A scheduler owner whose tasks take a set time on its own clock.
struct Owner {
    uint64_t clock_us = 0;
    uint32_t a_takes_us = 0;
    int a_runs = 0;
    int b_runs = 0;
    uint64_t b_at_us[4] = {};
    void a(uint64_t) {
        ++a_runs;
        clock_us += a_takes_us;
    }
    void b(uint64_t now_us) {
        if (b_runs < 4) b_at_us[b_runs] = now_us;
        ++b_runs;
    }
};

constexpr TaskRow<Owner> kOwnerRows[2] = {
    {"a", proto::Task::kLinkRx, 1000, nullptr, 0, 300, &Owner::a},
    {"b", proto::Task::kWrench, 1000, nullptr, 2500, 100, &Owner::b},
};

}  // namespace

TEST_CASE("app schedule: every row reports into one schema Task; every Task has its measure") {
    bool reported[proto::kTaskCount] = {};
    for (size_t i = 0; i < App::kTaskRows; ++i) {
        const App::Row& r = App::kTaskTable[i];
        REQUIRE(r.name != nullptr && r.name[0] != '\0');
        CHECK(proto::is_valid(r.report_as));
        CHECK(r.run != nullptr);
        CHECK(r.budget_us > 0 && r.budget_us <= 850);  // within the loop pass budget
        CHECK(r.rate_hz != nullptr || r.period_us > 0);
        for (size_t k = 0; k < i; ++k) CHECK(std::strcmp(App::kTaskTable[k].name, r.name) != 0);
        const size_t slot = static_cast<size_t>(r.report_as);
        if (slot < proto::kTaskCount) reported[slot] = true;
    }
    // Command dispatch and the servo bus exchange are measured outside the scheduler (in
    // on_frame and around the bus poll); every other Task slot has at least one row.
    for (size_t t = 0; t < proto::kTaskCount; ++t) {
        const auto task = static_cast<proto::Task>(t);
        if (task == proto::Task::kDispatch || task == proto::Task::kServoIo) {
            CHECK(!reported[t]);
        } else {
            CHECK(reported[t]);
        }
    }
    // The rows as the schema's Task list names them (the names the budget prints).
    CHECK(App::kTaskTable[row_index("link")].report_as == proto::Task::kLinkRx);
    CHECK(App::kTaskTable[row_index("trajectory")].report_as == proto::Task::kTrajectory);
    CHECK(App::kTaskTable[row_index("planner")].report_as == proto::Task::kTrajectory);
    CHECK(App::kTaskTable[row_index("joint_state")].report_as == proto::Task::kTelemetry);
    CHECK(App::kTaskTable[row_index("status")].report_as == proto::Task::kTelemetry);
    CHECK(App::kTaskTable[row_index("wrench")].report_as == proto::Task::kWrench);
    CHECK(App::kTaskTable[row_index("preview")].report_as == proto::Task::kPreview);
    CHECK(App::kTaskTable[row_index("housekeeping")].report_as == proto::Task::kHousekeeping);
    // The planner spends what the pass has left: it runs last.
    CHECK(row_index("planner") == App::kTaskRows - 1);
}

TEST_CASE("app schedule: the scheduler runs the table in order with periods from the parameters") {
    AppRig& rig = fresh_rig();
    const auto& s = rig.app.scheduler();
    REQUIRE(s.count() == App::kTaskRows);
    for (size_t i = 0; i < App::kTaskRows; ++i) {
        CHECK(&s.row(i) == &App::kTaskTable[i]);
        CHECK(std::strcmp(s.name(i), App::kTaskTable[i].name) == 0);
    }
    CHECK_EQ(s.period(row_index("link")), 1000u);
    CHECK_EQ(s.period(row_index("trajectory")), 2000u);
    CHECK_EQ(s.period(row_index("joint_state")), 10000u);  // 100 Hz
    CHECK_EQ(s.period(row_index("wrench")), 10000u);       // 100 Hz
    CHECK_EQ(s.period(row_index("preview")), 2000u);       // on: at the trajectory rate
    CHECK_EQ(s.period(row_index("status")), 200000u);      // 5 Hz
    CHECK_EQ(s.period(row_index("housekeeping")), 10000u);
    CHECK_EQ(s.period(row_index("planner")), 1000u);

    rig.run_for(100000);
    rig.open_session();
    proto::SetParam p;
    p.param_id = static_cast<uint16_t>(proto::ParamId::kPreviewHz);
    p.value = 0.0f;
    rig.send(p);
    p.param_id = static_cast<uint16_t>(proto::ParamId::kWrenchHz);
    p.value = 250.0f;
    rig.send(p);
    p.param_id = static_cast<uint16_t>(proto::ParamId::kStatusHz);
    p.value = 0.0f;
    rig.send(p);
    rig.run_for(5000);
    CHECK_EQ(s.period(row_index("preview")), 100000u);  // off: checks at 10 Hz
    CHECK_EQ(s.period(row_index("wrench")), 4000u);
    CHECK_EQ(s.period(row_index("status")), 100000u);
    CHECK_EQ(s.period(row_index("joint_state")), 10000u);
}

TEST_CASE("app schedule: WRENCH runs 5 ms and STATUS 1 ms off the 10 ms grid") {
    AppRig& rig = fresh_rig();  // begin() at t = 1 ms: every row runs in the first pass
    const auto& s = rig.app.scheduler();
    const size_t wrench = row_index("wrench");
    const size_t joint_state = row_index("joint_state");
    const size_t status = row_index("status");
    rig.run_for(500);
    CHECK_EQ(s.timing(wrench).runs, 1u);
    CHECK_EQ(s.timing(joint_state).runs, 1u);
    CHECK_EQ(s.timing(status).runs, 1u);
    rig.run_for(1000);  // t = 2.5 ms
    CHECK_EQ(s.timing(status).runs, 2u);
    rig.run_for(3000);  // 5.5 ms
    CHECK_EQ(s.timing(wrench).runs, 2u);
    CHECK_EQ(s.timing(joint_state).runs, 1u);
    rig.run_for(5000);  // 10.5 ms
    CHECK_EQ(s.timing(joint_state).runs, 2u);
    CHECK_EQ(s.timing(wrench).runs, 2u);
    rig.run_for(5000);  // 15.5 ms: the phase holds at the row's own period
    CHECK_EQ(s.timing(wrench).runs, 3u);
    CHECK_EQ(s.timing(joint_state).runs, 2u);
    CHECK_EQ(s.timing(status).runs, 2u);  // next at 202 ms
    rig.run_for(200000);
    CHECK_EQ(s.timing(status).runs, 3u);
}

TEST_CASE("scheduler: rows without a period wait; phase; over-budget runs are counted") {
    Owner o;
    uavarm::app::Scheduler<Owner, 2> s(kOwnerRows);
    const auto now = [&o] { return o.clock_us; };
    const auto cycles = [] { return 0u; };
    s.run_due(o, o.clock_us, now, cycles);
    CHECK(o.a_runs == 0 && o.b_runs == 0);  // no period set yet
    CHECK(s.next_due_us() == UINT64_MAX);
    s.set_period(0, 1000);
    s.set_period(1, 1000);
    s.set_period(2, 1000);  // no such row: ignored
    s.set_period(0, 0);     // 0 is not a period: ignored
    CHECK_EQ(s.period(0), 1000u);
    o.a_takes_us = 200;
    for (int pass = 0; pass < 6; ++pass) {
        o.clock_us = 1000u * static_cast<uint64_t>(pass);
        s.run_due(o, o.clock_us, now, cycles);
    }
    CHECK(o.a_runs == 6);
    // b: first at 0, then after its 2.5 ms phase, then every 1 ms.
    CHECK(o.b_runs == 4);
    CHECK(o.b_at_us[0] == 200 && o.b_at_us[1] == 3200 && o.b_at_us[2] == 4200);
    const TaskTiming& a = s.timing(0);
    CHECK_EQ(a.last_us, 200u);
    CHECK_EQ(a.over_budget, 0u);
    o.a_takes_us = 400;  // over its 300 us budget
    o.clock_us = 6000;
    s.run_due(o, o.clock_us, now, cycles);
    CHECK_EQ(s.timing(0).over_budget, 1u);
    CHECK_EQ(s.timing(0).worst_us, 400u);
    CHECK_EQ(s.timing(1).over_budget, 0u);
}

TEST_CASE("app schedule: a frame that wakes the loop between ticks is answered in that pass") {
    // The board wakes the loop when host bytes arrive (native: poll on the pty; the board:
    // the USB receive ring). That pass takes them, instead of leaving them for the link row's
    // next 1 ms tick; a pass the schedule asked for runs the rows as before.
    AppRig& rig = fresh_rig();
    rig.open_session();
    rig.heartbeats = false;
    // Step on the schedule's own times until the next wake is at least 2 us ahead.
    uint64_t now = rig.board.fake_clock.t_us;
    for (int i = 0; i < 10000 && rig.app.next_wake_us() < now + 2; ++i) {
        const uint64_t due = rig.app.next_wake_us();
        now = due > now ? due : now + 1;
        rig.board.fake_clock.t_us = now;
        rig.app.step();
        rig.drain();
    }
    const uint64_t wake = rig.app.next_wake_us();
    REQUIRE(wake >= now + 2);
    const uint32_t link_runs = rig.app.scheduler().timing(App::kLinkRow).runs;
    const int acks = rig.view.acks;
    proto::GetParam g;
    g.param_id = proto::kParams[0].id;
    const uint16_t seq = rig.send(g);
    rig.board.fake_clock.t_us = now + (wake - now) / 2;  // before anything is due
    rig.app.step();
    rig.drain();
    CHECK(rig.view.acks == acks + 1);
    CHECK(rig.view.last_ack.ack_seq == seq);
    CHECK(rig.app.scheduler().timing(App::kLinkRow).runs == link_runs + 1);
}
