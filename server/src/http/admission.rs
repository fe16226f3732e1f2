//! Admission of uploads: a fixed number of upload slots (bodies being read, or read and waiting
//! to enter the engine's queue), at most so many per client address, and a minimum data rate.
//! The slots bound the memory uploads take; the per-address cap and the rate keep one host, or
//! clients that trickle their bodies, from holding every slot while other uploads are refused.

use std::net::IpAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

// tokio's clock, so the tests can pause it; the same as std's outside tests.
use tokio::time::Instant;
use tokio_util::sync::CancellationToken;

/// Bytes an upload may receive before it needs a slot. Until then it costs about what its
/// connection's own buffers do, so it waits for nothing: the per-address connection cap bounds
/// how many there are, and the minimum rate cuts a trickling one off long before it gets here
/// (8 KiB/s × 5 s by default is 40 KiB). So clients trickling their bodies never hold slots,
/// from any address, and a normal upload beside them is admitted.
const PROBATION_BYTES: u64 = 64 * 1024;

/// Age after which an upload below the minimum rate may lose its slot to a new upload while
/// every slot is taken: longer than a round trip on any usable link, so a healthy upload has
/// begun to arrive by then, and much shorter than the grace period a lone slow upload gets.
const DISPLACEABLE_AFTER: Duration = Duration::from_secs(1);

/// How often a slow upload's average rate is checked after its grace period: it is cut off at
/// most this late, and the checks stay a handful per second per upload.
const RATE_CHECK_INTERVAL: Duration = Duration::from_millis(250);

/// The upload slots and who holds them.
pub struct UploadGate {
    max_slots: usize,
    /// Slots one client address may hold; 0 = no per-address cap.
    max_per_ip: usize,
    /// 0 = no minimum rate.
    min_bytes_per_s: u64,
    grace: Duration,
    /// The uploads holding a slot.
    holders: Mutex<Vec<Arc<Active>>>,
    next_id: AtomicU64,
}

/// One upload being received.
struct Active {
    id: u64,
    /// `None` when the connection's address is unknown (a router driven without the accept
    /// loop, as in unit tests): such uploads count against the slots only.
    ip: Option<IpAddr>,
    started: Instant,
    received: AtomicU64,
    /// Set once it holds a slot.
    holding: AtomicBool,
    /// Set when it needed a slot and none was free.
    refused: AtomicBool,
    /// Cleared once the body has arrived: a complete upload is never displaced.
    reading: AtomicBool,
    displaced: CancellationToken,
}

impl Active {
    /// Average body rate since admission, bytes/s.
    fn rate(&self, now: Instant) -> f64 {
        let elapsed = now.saturating_duration_since(self.started).as_secs_f64();
        self.received.load(Ordering::Relaxed) as f64 / elapsed.max(f64::MIN_POSITIVE)
    }

    fn is_displaceable(&self, now: Instant, min_bytes_per_s: u64) -> bool {
        self.reading.load(Ordering::Relaxed)
            && now.saturating_duration_since(self.started) >= DISPLACEABLE_AFTER
            && self.rate(now) < min_bytes_per_s as f64
    }
}

impl UploadGate {
    pub fn new(max_slots: usize, max_per_ip: usize, min_bytes_per_s: u64, grace: Duration) -> Self {
        Self {
            max_slots: max_slots.max(1),
            max_per_ip,
            min_bytes_per_s,
            grace,
            holders: Mutex::new(Vec::new()),
            next_id: AtomicU64::new(0),
        }
    }

    /// Starts timing an upload from `ip`; it takes a slot once it needs one
    /// ([`UploadSlot::receive`], [`UploadSlot::finish_reading`]).
    pub fn admit(self: &Arc<Self>, ip: Option<IpAddr>) -> UploadSlot {
        let entry = Arc::new(Active {
            id: self.next_id.fetch_add(1, Ordering::Relaxed),
            ip,
            started: Instant::now(),
            received: AtomicU64::new(0),
            holding: AtomicBool::new(false),
            refused: AtomicBool::new(false),
            reading: AtomicBool::new(true),
            displaced: CancellationToken::new(),
        });
        UploadSlot(Arc::new(Held { gate: self.clone(), entry }))
    }

    /// Gives `entry` a slot; `false` (answer 503) when every slot, or every slot its address
    /// may hold, is taken by an upload that is not displaceable. A displaced upload is told
    /// through [`UploadSlot::cut_off`]; its slot passes to the new one at once.
    fn claim(&self, entry: &Arc<Active>) -> bool {
        if entry.holding.load(Ordering::Relaxed) {
            return true;
        }
        let now = Instant::now();
        let mut holders = self.holders.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        let ip = entry.ip;
        let address_full = self.max_per_ip > 0
            && ip.is_some()
            && holders.iter().filter(|upload| upload.ip == ip).count() >= self.max_per_ip;
        let all_full = holders.len() >= self.max_slots;
        if address_full || all_full {
            // Displacing another address's upload would not make room within this address's cap.
            let victim = holders
                .iter()
                .enumerate()
                .filter(|(_, upload)| !address_full || upload.ip == ip)
                .filter(|(_, upload)| self.min_bytes_per_s > 0 && upload.is_displaceable(now, self.min_bytes_per_s))
                .min_by(|(_, a), (_, b)| a.rate(now).total_cmp(&b.rate(now)))
                .map(|(index, _)| index);
            let Some(victim) = victim else {
                entry.refused.store(true, Ordering::Relaxed);
                return false;
            };
            holders.swap_remove(victim).displaced.cancel();
        }
        entry.holding.store(true, Ordering::Relaxed);
        holders.push(entry.clone());
        true
    }

    /// Slots held now.
    pub fn in_use(&self) -> usize {
        self.holders.lock().unwrap_or_else(|poisoned| poisoned.into_inner()).len()
    }
}

/// An upload being received, and its slot once it holds one; dropping the last clone frees it.
#[derive(Clone)]
pub struct UploadSlot(Arc<Held>);

struct Held {
    gate: Arc<UploadGate>,
    entry: Arc<Active>,
}

impl UploadSlot {
    /// Counts `bytes` more of the body; past the probation it needs a slot: `false` when it
    /// gets none (then [`refused`](Self::refused) is true).
    pub fn receive(&self, bytes: usize) -> bool {
        let Held { gate, entry } = &*self.0;
        let total = entry.received.fetch_add(bytes as u64, Ordering::Relaxed) + bytes as u64;
        total < PROBATION_BYTES || gate.claim(entry)
    }

    /// The body has arrived: it needs a slot until the engine's queue takes the upload (`false`:
    /// none is free), and it cannot be displaced any more.
    pub fn finish_reading(&self) -> bool {
        let Held { gate, entry } = &*self.0;
        entry.reading.store(false, Ordering::Relaxed);
        gate.claim(entry)
    }

    /// Whether the upload needed a slot and none was free.
    pub fn refused(&self) -> bool {
        self.0.entry.refused.load(Ordering::Relaxed)
    }

    /// The minimum rate in force, bytes/s (0 = none).
    pub fn min_bytes_per_s(&self) -> u64 {
        self.0.gate.min_bytes_per_s
    }

    /// Resolves when this upload must be cut off: its slot was given to another upload, or
    /// after the grace period its average rate is below the minimum. Never, without a minimum.
    pub async fn cut_off(&self) {
        let Held { gate, entry } = &*self.0;
        let min = gate.min_bytes_per_s;
        if min == 0 {
            return std::future::pending().await;
        }
        let too_slow = async {
            tokio::time::sleep_until(entry.started + gate.grace).await;
            while entry.rate(Instant::now()) >= min as f64 {
                tokio::time::sleep(RATE_CHECK_INTERVAL).await;
            }
        };
        tokio::select! {
            () = entry.displaced.cancelled() => {}
            () = too_slow => {}
        }
    }
}

impl Drop for Held {
    fn drop(&mut self) {
        let mut holders = self.gate.holders.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        // Absent before it claimed a slot, or when it was displaced: its slot already belongs
        // to another upload.
        if let Some(index) = holders.iter().position(|upload| upload.id == self.entry.id) {
            holders.swap_remove(index);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ip(last: u8) -> Option<IpAddr> {
        Some(IpAddr::from([10, 0, 0, last]))
    }

    /// An upload from `ip` that has arrived whole: `None` when it gets no slot.
    fn complete(gate: &Arc<UploadGate>, ip: Option<IpAddr>) -> Option<UploadSlot> {
        let slot = gate.admit(ip);
        slot.finish_reading().then_some(slot)
    }

    #[test]
    fn an_address_holds_at_most_its_share_and_dropped_slots_come_back() {
        let gate = Arc::new(UploadGate::new(4, 2, 0, Duration::from_secs(5)));
        let a1 = complete(&gate, ip(1)).unwrap();
        let _a2 = complete(&gate, ip(1)).unwrap();
        assert!(complete(&gate, ip(1)).is_none(), "a third slot for one address");
        let _b1 = complete(&gate, ip(2)).unwrap();
        let _b2 = complete(&gate, ip(2)).unwrap();
        assert!(complete(&gate, ip(3)).is_none(), "every slot is taken");
        drop(a1);
        let _c1 = complete(&gate, ip(3)).expect("the freed slot");
        assert_eq!(gate.in_use(), 4);
    }

    #[test]
    fn an_upload_needs_a_slot_only_past_its_probation() {
        let gate = Arc::new(UploadGate::new(1, 0, 0, Duration::from_secs(5)));
        let _holder = complete(&gate, ip(1)).unwrap();
        let upload = gate.admit(ip(2));
        assert!(upload.receive(PROBATION_BYTES as usize - 1));
        assert!(!upload.refused());
        assert!(!upload.receive(1));
        assert!(upload.refused());
    }

    #[tokio::test(start_paused = true)]
    async fn a_slow_upload_gives_its_slot_to_a_new_one_once_it_is_displaceable() {
        let gate = Arc::new(UploadGate::new(1, 0, 1000, Duration::from_secs(60)));
        let slow = gate.admit(ip(1));
        assert!(slow.receive(PROBATION_BYTES as usize));
        // Too young to judge: the new upload is refused.
        assert!(complete(&gate, ip(2)).is_none());
        tokio::time::advance(DISPLACEABLE_AFTER * 100).await;
        let fast = gate.admit(ip(2));
        assert!(fast.finish_reading(), "the slow upload's slot");
        tokio::time::timeout(Duration::from_millis(1), slow.cut_off()).await.expect("the slow upload is told");
        drop(slow);
        assert_eq!(gate.in_use(), 1, "dropping the displaced upload frees nothing twice");
        // A finished upload is never displaced, whatever its rate.
        tokio::time::advance(DISPLACEABLE_AFTER).await;
        assert!(complete(&gate, ip(3)).is_none());
    }

    #[tokio::test(start_paused = true)]
    async fn an_upload_below_the_minimum_rate_is_cut_off_after_the_grace_period() {
        let gate = Arc::new(UploadGate::new(4, 0, 1000, Duration::from_secs(5)));
        let slot = gate.admit(ip(1));
        assert!(slot.receive(4000));
        // 4000 B over 5 s is 800 B/s: under the 1000 B/s minimum.
        let started = Instant::now();
        slot.cut_off().await;
        assert_eq!(started.elapsed(), Duration::from_secs(5));
    }
}
