//! Which DDS participants are a run's own. On plain DDS any participant on the domain may write
//! on a run's topics (a stranger's `Progress` once took over the launcher's bar, and its
//! `CommandResult` answered `lifelong inject` for the scheduler), so the run's readers take
//! what the run's own participants wrote and count the rest.

use crate::ros::ParticipantId;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::{Arc, Mutex};

/// The participants of one run, as its launcher learns them (its own, and each node process's
/// announcement on its output pipe), shared by the threads that read the run's topics.
#[derive(Debug, Clone, Default)]
pub struct RunParticipants(Arc<Mutex<BTreeSet<ParticipantId>>>);

impl RunParticipants {
    /// Counts `participant` as the run's from now on.
    pub fn admit(&self, participant: ParticipantId) {
        self.lock().insert(participant);
    }

    /// Whether `participant` is the run's.
    pub fn contains(&self, participant: &ParticipantId) -> bool {
        self.lock().contains(participant)
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, BTreeSet<ParticipantId>> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// Messages a reader set aside because their writer was not the run's when they came, by
/// participant. A node's first message can outrun its announcement, so what counts as a
/// stranger's is decided at the end: participants the run admitted later are not strangers.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Skipped(BTreeMap<ParticipantId, u64>);

impl Skipped {
    /// One more message of `participant` set aside.
    pub fn add(&mut self, participant: ParticipantId) {
        *self.0.entry(participant).or_default() += 1;
    }

    /// Messages from participants that are not the run's (`run` as it stands now), and how many
    /// such participants wrote them.
    pub fn strangers(&self, run: &RunParticipants) -> StrangerCount {
        let mut count = StrangerCount::default();
        for (participant, n) in &self.0 {
            if !run.contains(participant) {
                count.messages += n;
                count.participants += 1;
            }
        }
        count
    }
}

/// What strangers wrote that a reader did not take.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StrangerCount {
    /// Messages.
    pub messages: u64,
    /// Participants that wrote them.
    pub participants: u64,
}

impl std::fmt::Display for StrangerCount {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = |n: u64| if n == 1 { "" } else { "s" };
        write!(
            f,
            "{} message{} from {} participant{} outside the run",
            self.messages,
            s(self.messages),
            self.participants,
            s(self.participants)
        )
    }
}

/// Samples a reader never got, from the writers' sequence numbers (RTPS numbers each writer's
/// samples from 1 with no gaps; a reliable keep-last writer drops the oldest unacknowledged
/// sample when its history is full, which is what happens to a reader that stops reading: a
/// recorder in a launcher stopped by SIGSTOP kept 42 of about 147 messages and said nothing).
#[derive(Debug, Clone, Default)]
pub struct Gaps {
    last: BTreeMap<crate::WriterId, i64>,
    missed: u64,
}

impl Gaps {
    /// Notes sample number `sequence` of `writer`; how many samples before it this reader
    /// never saw (for a writer's first sample: all before it, since the run's readers start
    /// before its writers and should see every sample from number 1).
    pub fn note(&mut self, writer: crate::WriterId, sequence: i64) -> u64 {
        let key = writer;
        let missed = match self.last.get(&key) {
            Some(&last) if sequence > last => (sequence - last - 1) as u64,
            // A repeat or an older sample: nothing new was missed.
            Some(_) => 0,
            // RTPS's first sample is number 1.
            None => sequence.saturating_sub(1).max(0) as u64,
        };
        let last = self.last.entry(key).or_insert(sequence);
        *last = (*last).max(sequence);
        self.missed += missed;
        missed
    }

    /// Samples never seen, over all writers.
    pub fn missed(&self) -> u64 {
        self.missed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn participant(n: u8) -> ParticipantId {
        format!("{n:02x}{}", "00".repeat(11)).parse().unwrap()
    }

    #[test]
    fn a_participant_admitted_after_its_first_messages_is_not_counted_a_stranger() {
        let run = RunParticipants::default();
        let mut skipped = Skipped::default();
        skipped.add(participant(1));
        skipped.add(participant(2));
        skipped.add(participant(2));
        assert_eq!(
            skipped.strangers(&run),
            StrangerCount {
                messages: 3,
                participants: 2
            }
        );
        run.admit(participant(1));
        let left = skipped.strangers(&run);
        assert_eq!(
            left,
            StrangerCount {
                messages: 2,
                participants: 1
            }
        );
        assert_eq!(
            left.to_string(),
            "2 messages from 1 participant outside the run"
        );
    }

    #[test]
    fn gaps_count_the_samples_between_sequence_numbers_per_writer() {
        let a = crate::WriterId::from([1; 16]);
        let b = crate::WriterId::from([2; 16]);
        let mut gaps = Gaps::default();
        assert_eq!(gaps.note(a, 1), 0);
        assert_eq!(gaps.note(a, 2), 0);
        // 3, 4 and 5 never came.
        assert_eq!(gaps.note(a, 6), 3);
        // Another writer's numbers are its own; its first sample is its 3rd: two missed.
        assert_eq!(gaps.note(b, 3), 2);
        // A repeat (a reliable resend) or an older sample misses nothing.
        assert_eq!(gaps.note(a, 6), 0);
        assert_eq!(gaps.note(a, 4), 0);
        assert_eq!(gaps.note(a, 7), 0);
        assert_eq!(gaps.missed(), 5);
    }

    #[test]
    fn a_participant_id_reads_back_what_it_writes_and_refuses_other_text() {
        let id = crate::WriterId::from([0xab; 16]).participant();
        assert_eq!(id.to_string(), "ab".repeat(12));
        assert_eq!(id.to_string().parse::<ParticipantId>(), Ok(id));
        assert_eq!(
            ParticipantId::from_announcement(&format!("{}\n", id.announcement())),
            Some(id)
        );
        assert_eq!(
            ParticipantId::from_announcement("lifelong node participant zz"),
            None
        );
        assert_eq!(ParticipantId::from_announcement("INFO started"), None);
        for bad in [
            "",
            "ab",
            &"ab".repeat(13),
            &format!("{}g", "a".repeat(23)),
            &"é".repeat(12),
        ] {
            let e = bad.parse::<ParticipantId>().unwrap_err();
            assert!(e.contains("expected 24 hex digits"), "{e}");
        }
    }
}
