//! Memory a dance document costs while it is read, measured by a counting allocator: the peak of
//! bytes held during `read_json` beyond those held before it, against the document's own size.
//! The bound documented for `--max-motion-bytes` (README, docs/cli.md) is [`PEAK_PER_DOCUMENT_BYTE`]
//! times the document; hostile shapes (empty rows, one endless row, huge string lists) must stay
//! inside it as well as real documents.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use duodance_export::synthetic::synthetic_duet;
use duodance_export::{encode, read_json, ExportOptions, Format};

/// Bytes allocated while reading, per byte of document, at most.
const PEAK_PER_DOCUMENT_BYTE: f64 = 6.0;

struct Counting;

static HELD: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator and only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let held = HELD.fetch_add(layout.size(), Ordering::SeqCst) + layout.size();
        PEAK.fetch_max(held, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        HELD.fetch_sub(layout.size(), Ordering::SeqCst);
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// The counters are process-wide: one measurement at a time.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// Peak bytes held while `bytes` is read, beyond those held before.
fn peak_while_reading(bytes: &[u8]) -> usize {
    let _alone = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let before = HELD.load(Ordering::SeqCst);
    PEAK.store(before, Ordering::SeqCst);
    let result = read_json(bytes, 100_000);
    let peak = PEAK.load(Ordering::SeqCst) - before;
    drop(result);
    peak
}

/// A document written by the service, with `edit` applied to its JSON text.
fn document(frames: usize, edit: impl FnOnce(String) -> String) -> Vec<u8> {
    let bytes = encode(&synthetic_duet(frames), Format::Json, &ExportOptions::default()).unwrap();
    edit(String::from_utf8(bytes).unwrap()).into_bytes()
}

/// Replaces the array that follows `"key":` in the lead's part of the document with `array`.
fn replace_lead_array(text: String, key: &str, array: &str) -> String {
    let lead = text.find("\"lead\"").unwrap();
    let start = lead + text[lead..].find(&format!("\"{key}\":")).unwrap() + key.len() + 3;
    let mut depth = 0;
    let end = start
        + text[start..]
            .char_indices()
            .find(|&(_, c)| {
                depth += match c {
                    '[' => 1,
                    ']' => -1,
                    _ => 0,
                };
                depth == 0
            })
            .unwrap()
            .0
        + 1;
    format!("{}{array}{}", &text[..start], &text[end..])
}

#[test]
fn reading_a_document_costs_at_most_a_few_times_its_size_whatever_its_shape() {
    const SIZE: usize = 8 << 20;
    let repeat = |item: &str, times: usize| format!("[{}]", vec![item; times].join(","));
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("a real 10-minute dance", document(18_000, |t| t)),
        ("8 MB of empty rows", document(30, |t| replace_lead_array(t, "positions", &repeat("[]", SIZE / 3)))),
        ("one 8 MB row", document(30, |t| replace_lead_array(t, "positions", &repeat(&repeat("0", SIZE / 2), 1)))),
        (
            "8 MB of rows of 88 zeros",
            document(30, |t| replace_lead_array(t, "rotations", &repeat(&repeat("0", 88), SIZE / 178))),
        ),
        ("8 MB of one-number rows", document(30, |t| replace_lead_array(t, "rotations", &repeat("[0]", SIZE / 4)))),
        ("8 MB of empty warnings", document(30, |t| replace_lead_array(t, "joint_names", &repeat("\"\"", SIZE / 3)))),
    ];
    let mut report = Vec::new();
    for (label, bytes) in &cases {
        let peak = peak_while_reading(bytes);
        let ratio = peak as f64 / bytes.len() as f64;
        report.push(format!(
            "{label}: {:.1} MB document, peak {:.1} MB ({ratio:.2}×)",
            bytes.len() as f64 / 1e6,
            peak as f64 / 1e6
        ));
        assert!(ratio <= PEAK_PER_DOCUMENT_BYTE, "{}", report.join("\n"));
    }
    println!("{}", report.join("\n"));
}
