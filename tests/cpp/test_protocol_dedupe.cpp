// Sequence de-duplication of commands.
#include "core/protocol/dedupe.hpp"
#include "testing.hpp"

using namespace uavarm::proto;

TEST_CASE("dedupe: a retransmission is found with its outcome, a new command is not") {
    SeqDeduper d;
    CHECK(d.find(1, 0x03, 0xAAAA0001u) == nullptr);
    d.record(1, 0x03, 0xAAAA0001u, CommandOutcome{0, 0});
    d.record(2, 0x07, 0xAAAA0002u, CommandOutcome{5, 0x21});
    const CommandOutcome* a = d.find(1, 0x03, 0xAAAA0001u);
    REQUIRE(a != nullptr);
    CHECK(a->nack_code == 0);
    const CommandOutcome* b = d.find(2, 0x07, 0xAAAA0002u);
    REQUIRE(b != nullptr);
    CHECK(b->nack_code == 5);
    CHECK(b->detail == 0x21);
    // Same sequence but other bytes (another command after a host restart): not a duplicate.
    CHECK(d.find(1, 0x03, 0xBBBB0001u) == nullptr);
    CHECK(d.find(1, 0x04, 0xAAAA0001u) == nullptr);
    CHECK(d.size() == 2u);
}

TEST_CASE("dedupe: keeps the newest kSlots commands and forgets on clear") {
    SeqDeduper d;
    for (uint16_t s = 0; s < SeqDeduper::kSlots + 4; ++s)
        d.record(s, 0x03, 1000u + s, CommandOutcome{0, s});
    CHECK(d.size() == SeqDeduper::kSlots);
    for (uint16_t s = 0; s < 4; ++s) CHECK(d.find(s, 0x03, 1000u + s) == nullptr);
    for (uint16_t s = 4; s < SeqDeduper::kSlots + 4; ++s) {
        const CommandOutcome* o = d.find(s, 0x03, 1000u + s);
        REQUIRE(o != nullptr);
        CHECK(o->detail == s);
    }
    d.clear();
    CHECK(d.size() == 0u);
    CHECK(d.find(10, 0x03, 1010u) == nullptr);
}

TEST_CASE("dedupe: sequence wrap-around keeps working") {
    SeqDeduper d;
    d.record(0xFFFF, 0x05, 7u, CommandOutcome{0, 0});
    d.record(0x0000, 0x05, 8u, CommandOutcome{8, 1});
    CHECK(d.find(0xFFFF, 0x05, 7u) != nullptr);
    const CommandOutcome* o = d.find(0x0000, 0x05, 8u);
    REQUIRE(o != nullptr);
    CHECK(o->nack_code == 8);
}

TEST_CASE("dedupe: covers every sequence until an entry is dropped, then only newer ones") {
    SeqDeduper d;
    CHECK(d.covers(0));
    CHECK(d.covers(0x8000));
    for (uint16_t s = 100; s < 100 + SeqDeduper::kSlots; ++s)
        d.record(s, 0x03, s, CommandOutcome{});
    CHECK(d.covers(99));  // full, but nothing dropped yet: 99 never ran
    d.record(200, 0x03, 200u, CommandOutcome{});  // drops 100
    CHECK(!d.covers(100));
    CHECK(!d.covers(99));
    CHECK(d.covers(101));
    CHECK(d.covers(201));
    d.clear();
    CHECK(d.covers(100));
}

TEST_CASE("dedupe: a retry that ran after newer commands: the newest dropped number counts") {
    SeqDeduper d;
    // 11 ran before 10 (10's first copy was lost, its retry came later).
    d.record(11, 0x03, 11u, CommandOutcome{});
    d.record(10, 0x03, 10u, CommandOutcome{});
    for (uint16_t s = 12; s < 12 + SeqDeduper::kSlots - 2; ++s)
        d.record(s, 0x03, s, CommandOutcome{});
    d.record(40, 0x03, 40u, CommandOutcome{});  // drops 11, keeps 10
    CHECK(d.find(11, 0x03, 11u) == nullptr);
    CHECK(d.find(10, 0x03, 10u) != nullptr);
    CHECK(!d.covers(11));  // may have run: not vouched for although 10, older, is still here
    CHECK(d.covers(12));
    d.record(41, 0x03, 41u, CommandOutcome{});  // drops 10: 11 stays the newest dropped
    CHECK(!d.covers(11));
    CHECK(d.covers(12));
}

TEST_CASE("dedupe: covers across the sequence wrap") {
    SeqDeduper d;
    for (uint16_t k = 0; k <= SeqDeduper::kSlots; ++k) {
        const uint16_t s = static_cast<uint16_t>(0xFFF8u + k);
        d.record(s, 0x03, s, CommandOutcome{});
    }  // 0xFFF8 dropped
    CHECK(!d.covers(0xFFF8));
    CHECK(!d.covers(0xFFF0));
    CHECK(d.covers(0xFFF9));
    CHECK(d.covers(0x0009));
}
