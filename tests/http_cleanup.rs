//! The contact clean-up over HTTP, on the real engine (tiny test model): on by default and
//! recorded in the document, `cleanup=false` for the sampler's raw motion, a given lead kept.

use duodance_e2e::{post_dance, short_clip, tiny_model_engine, TestServer};
use duodance_export::read_json;
use duodance_motion::contact_metrics::{measure, FLOOR_TOLERANCE_M};
use reqwest::multipart::{Form, Part};
use serde_json::Value;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_cleanup_puts_feet_on_the_floor_by_default_and_can_be_turned_off() {
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(tiny_model_engine(1, 4), data.path(), &[]).await;
    let cleaned = post_dance(&server, "steps=2&seed=4").await;
    let raw = post_dance(&server, "steps=2&seed=4&cleanup=false").await;

    let document: Value = serde_json::from_slice(&cleaned).unwrap();
    let record = &document["generation"]["cleanup"];
    assert!(record["lead"]["plants"].is_u64() && record["follow"]["floor_lifts"].is_u64(), "{record}");
    assert!(
        record["partners"]["pushed_frames"].is_u64() && record["partners"]["largest_push_m"].is_number(),
        "{record}"
    );
    let raw_document: Value = serde_json::from_slice(&raw).unwrap();
    assert!(raw_document["generation"].get("cleanup").is_none(), "cleanup=false still cleaned");

    let (cleaned, raw) = (read_json(&cleaned, 100_000).unwrap(), read_json(&raw, 100_000).unwrap());
    let (after, before) = (measure(&cleaned), measure(&raw));
    assert!(after.lowest_foot_m >= -FLOOR_TOLERANCE_M, "{after:?}");
    assert_eq!(after.under_floor, 0.0, "{after:?}");
    assert!(after.overlap <= before.overlap, "{after:?}");
    // The legs change, the arms may reach back to a hold, and a dancer may move sideways away
    // from the partner; the pelvis and the spine and head above it keep their motion relative
    // to the root, which keeps its height.
    for (a, b) in [(&cleaned.lead, &raw.lead), (&cleaned.follow, &raw.follow)] {
        for f in 0..a.frame_count() {
            let (shifted, root) = (a.root_translation[f], b.root_translation[f]);
            assert!((shifted[1] - root[1]).abs() < 1e-6, "frame {f}: the root moved up or down");
            for j in [0, 3, 6, 9, 12, 15] {
                let (p, q) = (a.frame_positions(f)[j], b.frame_positions(f)[j]);
                assert!(
                    (0..3).all(|k| ((p[k] - shifted[k]) - (q[k] - root[k])).abs() < 1e-4),
                    "frame {f} joint {j}: {p:?} vs {q:?}"
                );
            }
        }
    }
    println!("raw {before:?}\ncleaned {after:?}");

    // Reactive mode: the given lead is not cleaned (it comes back as the engine keeps it).
    let form = Form::new()
        .part("audio", Part::bytes(short_clip()).file_name("clip.wav"))
        .part("lead", Part::bytes(serde_json::to_vec(&raw_document).unwrap()).file_name("lead.json"));
    let reactive = server.client.post(server.url("/v1/dances?steps=2&seed=5")).multipart(form).send().await.unwrap();
    assert_eq!(reactive.status(), 200);
    let reactive: Value = reactive.json().await.unwrap();
    assert!(reactive["generation"]["cleanup"]["lead"].is_null(), "{}", reactive["generation"]["cleanup"]);
    assert!(reactive["generation"]["cleanup"]["follow"].is_object());
    server.stop().await.unwrap();
}
