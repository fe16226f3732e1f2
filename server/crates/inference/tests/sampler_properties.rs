//! Properties of the sampler that hold for any denoiser, checked with fakes and oracles (no
//! model): the DDIM chain ends at a fixed prediction, guidance mixes as documented, seeds are
//! reproducible, batching does not change results, cancellation and progress work, stitching
//! assembles a consistent world motion, and inpainting keeps the given motion.

use std::cell::{Cell, RefCell};

use duodance_inference::denoiser::{DenoiseError, WINDOW_VALUES};
use duodance_inference::manifest::{OVERLAP_FRAMES, WINDOW_FRAMES};
use duodance_inference::{
    sample_song, AudioContext, Constraints, ContextInput, Denoiser, DenoiserInput, EarlyGuidance, FakeDenoiser,
    Normalizer, SampleError, SamplerSettings, SeededNoise, StepHooks,
};
use duodance_motion::representation::{DANCER_DIMS, PAIR_DIMS};

const DIMS: usize = 4;

fn identity_normalizer() -> Normalizer {
    Normalizer {
        motion_mean: vec![0.0; PAIR_DIMS],
        motion_std: vec![1.0; PAIR_DIMS],
        audio_mean: vec![0.0; DIMS],
        audio_std: vec![1.0; DIMS],
    }
}

fn alphas() -> Vec<f64> {
    (0..1000).map(|t| ((t as f64 + 1.0) / 1001.0 * std::f64::consts::FRAC_PI_2).cos().powi(2).max(1e-4)).collect()
}

fn audio(frames: usize) -> Vec<f32> {
    (0..frames * DIMS).map(|i| ((i as f32) * 0.37).sin()).collect()
}

fn settings(steps: u32, guidance: f32) -> SamplerSettings {
    SamplerSettings { steps, guidance, early_guidance: None, eta: 0.0, max_batch: 3 }
}

fn run(
    denoiser: &mut dyn Denoiser,
    frames: usize,
    settings: &SamplerSettings,
    constraints: &Constraints,
    seed: u64,
) -> Vec<f32> {
    sample_song(
        denoiser,
        &audio(frames),
        &identity_normalizer(),
        &alphas(),
        settings,
        constraints,
        &mut SeededNoise::new(seed),
        &StepHooks::none(),
    )
    .unwrap()
    .motion
}

/// Predicts a fixed motion per window: `value(frame, dim, audio_mask)`; its context is the mask.
struct Oracle<F: Fn(usize, usize, f32) -> f32 + Send> {
    value: F,
}

impl<F: Fn(usize, usize, f32) -> f32 + Send> Denoiser for Oracle<F> {
    fn audio_dims(&self) -> usize {
        DIMS
    }
    fn context_values(&self) -> &[usize] {
        &[1]
    }
    fn encode_audio(&mut self, input: &ContextInput<'_>, context: &mut AudioContext) -> Result<(), DenoiseError> {
        context.extend(&[input.audio_mask])
    }
    fn denoise(&mut self, input: &DenoiserInput<'_>, x0: &mut [f32]) -> Result<(), DenoiseError> {
        for (row, window) in x0.chunks_exact_mut(WINDOW_VALUES).enumerate() {
            for (i, v) in window.iter_mut().enumerate() {
                *v = (self.value)(i / PAIR_DIMS, i % PAIR_DIMS, input.context.tensors[0][row]);
            }
        }
        Ok(())
    }
}

/// The fake denoiser, counting the windows it encodes and the rows it denoises.
struct Counting {
    fake: FakeDenoiser,
    encoded_masks: Vec<f32>,
    denoised_rows: usize,
}

impl Denoiser for Counting {
    fn audio_dims(&self) -> usize {
        self.fake.audio_dims()
    }
    fn context_values(&self) -> &[usize] {
        self.fake.context_values()
    }
    fn encode_audio(&mut self, input: &ContextInput<'_>, context: &mut AudioContext) -> Result<(), DenoiseError> {
        self.encoded_masks.extend_from_slice(input.audio_mask);
        self.fake.encode_audio(input, context)
    }
    fn denoise(&mut self, input: &DenoiserInput<'_>, x0: &mut [f32]) -> Result<(), DenoiseError> {
        self.denoised_rows += input.rows();
        self.fake.denoise(input, x0)
    }
}

#[test]
fn the_audio_context_is_computed_once_per_request_and_only_for_rows_that_run() {
    // 700 frames = 9 windows, max_batch 3, 6 steps.
    for (guidance, masks, rows_per_step) in
        [(2.0f32, [vec![1.0; 9], vec![0.0]].concat(), 18), (1.0, vec![1.0; 9], 9), (0.0, vec![0.0], 9)]
    {
        let mut counting = Counting { fake: FakeDenoiser::new(DIMS), encoded_masks: vec![], denoised_rows: 0 };
        let cached = run(&mut counting, 700, &settings(6, guidance), &Constraints::default(), 3);
        assert_eq!(counting.encoded_masks, masks, "g = {guidance}");
        assert_eq!(counting.denoised_rows, 6 * rows_per_step, "g = {guidance}");
        assert_eq!(cached, run(&mut FakeDenoiser::new(DIMS), 700, &settings(6, guidance), &Constraints::default(), 3));
    }
}

#[test]
fn a_fixed_prediction_is_the_result_and_guidance_extrapolates() {
    // Conditional prediction 3, unconditional 1: x0 = 1 + g·(3 − 1).
    let mut oracle = Oracle { value: |_, _, mask| if mask == 1.0 { 3.0 } else { 1.0 } };
    for (guidance, want) in [(2.0f32, 5.0f32), (1.0, 3.0), (0.0, 1.0), (0.5, 2.0)] {
        let motion = run(&mut oracle, 100, &settings(7, guidance), &Constraints::default(), 1);
        assert!(motion.iter().all(|v| (v - want).abs() < 1e-4), "g = {guidance}: {:?}", &motion[..4]);
    }
}

#[test]
fn early_guidance_weights_only_the_steps_at_or_above_its_min_t() {
    // 4 steps from t = 999, 749, 499, 249; the result is the last step's guided x0 (from t = 249).
    let mut oracle = Oracle { value: |_, _, mask| if mask == 1.0 { 3.0 } else { 1.0 } };
    let early =
        |min_t, weight| SamplerSettings { early_guidance: Some(EarlyGuidance { min_t, weight }), ..settings(4, 2.0) };
    for (min_t, want) in [(250, 5.0f32), (249, 9.0)] {
        let motion = run(&mut oracle, 100, &early(min_t, 4.0), &Constraints::default(), 1);
        assert!(motion.iter().all(|v| (v - want).abs() < 1e-4), "min_t {min_t}: {:?}", &motion[..4]);
    }
    // Conditional rows only (g = 1) except the two steps from t ≥ 500 at g = 2: the null context
    // is encoded once, and its rows run at those two steps only (one window: 2 + 2 + 1 + 1 rows).
    let mut counting = Counting { fake: FakeDenoiser::new(DIMS), encoded_masks: vec![], denoised_rows: 0 };
    let schedule =
        SamplerSettings { early_guidance: Some(EarlyGuidance { min_t: 500, weight: 2.0 }), ..settings(4, 1.0) };
    run(&mut counting, 100, &schedule, &Constraints::default(), 1);
    assert_eq!((counting.encoded_masks, counting.denoised_rows), (vec![1.0, 0.0], 6));
}

#[test]
fn same_seed_same_bits_other_seed_other_motion() {
    let s = settings(5, 2.0);
    let a = run(&mut FakeDenoiser::new(DIMS), 400, &s, &Constraints::default(), 42);
    let b = run(&mut FakeDenoiser::new(DIMS), 400, &s, &Constraints::default(), 42);
    let c = run(&mut FakeDenoiser::new(DIMS), 400, &s, &Constraints::default(), 43);
    assert_eq!(a.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), b.iter().map(|v| v.to_bits()).collect::<Vec<_>>());
    assert_ne!(a, c);
    assert_eq!(a.len(), 400 * PAIR_DIMS);
}

#[test]
fn batch_size_does_not_change_the_result() {
    let one = SamplerSettings { max_batch: 1, ..settings(4, 2.0) };
    let many = SamplerSettings { max_batch: 64, ..settings(4, 2.0) };
    let a = run(&mut FakeDenoiser::new(DIMS), 700, &one, &Constraints::default(), 9);
    let b = run(&mut FakeDenoiser::new(DIMS), 700, &many, &Constraints::default(), 9);
    assert_eq!(a, b);
}

#[test]
fn progress_is_reported_per_step_and_cancellation_stops_between_steps() {
    let reported = RefCell::new(Vec::new());
    let cancel_after = Cell::new(false);
    let on_step = |done: u32, of: u32| {
        reported.borrow_mut().push((done, of));
        if done == 3 {
            cancel_after.set(true);
        }
    };
    let is_canceled = || cancel_after.get();
    let hooks = StepHooks { on_step: &on_step, is_canceled: &is_canceled };
    let result = sample_song(
        &mut FakeDenoiser::new(DIMS),
        &audio(200),
        &identity_normalizer(),
        &alphas(),
        &settings(10, 2.0),
        &Constraints::default(),
        &mut SeededNoise::new(1),
        &hooks,
    );
    assert!(matches!(result, Err(SampleError::Canceled)));
    assert_eq!(*reported.borrow(), vec![(1, 10), (2, 10), (3, 10)]);
}

#[test]
fn bad_settings_and_inputs_are_errors() {
    let mut fake = FakeDenoiser::new(DIMS);
    let bad = [
        SamplerSettings { steps: 0, ..settings(1, 2.0) },
        SamplerSettings { steps: 1001, ..settings(1, 2.0) },
        SamplerSettings { eta: 1.5, ..settings(1, 2.0) },
        SamplerSettings { guidance: f32::NAN, ..settings(1, 2.0) },
        SamplerSettings { early_guidance: Some(EarlyGuidance { min_t: 0, weight: f32::INFINITY }), ..settings(1, 2.0) },
        SamplerSettings { max_batch: 0, ..settings(1, 2.0) },
    ];
    for s in bad {
        let result = sample_song(
            &mut fake,
            &audio(10),
            &identity_normalizer(),
            &alphas(),
            &s,
            &Constraints::default(),
            &mut SeededNoise::new(1),
            &StepHooks::none(),
        );
        assert!(matches!(result, Err(SampleError::Settings(_))), "{s:?}");
    }
    let ragged = sample_song(
        &mut fake,
        &[0.0; 7],
        &identity_normalizer(),
        &alphas(),
        &settings(1, 2.0),
        &Constraints::default(),
        &mut SeededNoise::new(1),
        &StepHooks::none(),
    );
    assert!(matches!(ragged, Err(SampleError::Audio { .. })));
}

/// A dancer walking along +Z at `speed` m/frame, facing +Z: joint positions of one frame.
fn walker(z: f32, x: f32) -> [[f32; 3]; 22] {
    let mut joints = [[x, 1.0, z]; 22];
    joints[0] = [x, 0.9, z];
    joints[1] = [x + 0.1, 0.85, z]; // left hip at +X
    joints[2] = [x - 0.1, 0.85, z];
    joints[16] = [x + 0.2, 1.4, z];
    joints[17] = [x - 0.2, 1.4, z];
    joints
}

#[test]
fn stitched_windows_assemble_into_one_continuous_walk() {
    // Every window predicts the same walk in its own frame, starting at the origin; stitched and
    // assembled, the song must be one straight walk: pelvis z = speed · song frame.
    let speed = 0.02f32;
    let walk_value = move |frame: usize, dim: usize, _: f32| {
        let dancer = dim / DANCER_DIMS;
        let d = dim % DANCER_DIMS;
        let x = if dancer == 0 { 0.0 } else { 0.7 };
        match d {
            0..=65 => walker(speed * frame as f32, x)[d / 3][d % 3],
            66..=131 if d % 3 == 2 => speed,
            _ => 0.0,
        }
    };
    let frames = 601;
    let motion = run(&mut Oracle { value: walk_value }, frames, &settings(4, 2.0), &Constraints::default(), 3);
    for f in 0..frames {
        let lead_z = motion[f * PAIR_DIMS + 2];
        let follow_x = motion[f * PAIR_DIMS + DANCER_DIMS];
        assert!((lead_z - speed * f as f32).abs() < 1e-4, "frame {f}: z = {lead_z}");
        assert!((follow_x - 0.7).abs() < 1e-4, "frame {f}: follow x = {follow_x}");
    }
}

/// A lead that walks a curve and turns, world coordinates, canonical at frame 0: `[frames, 262]`.
fn turning_lead(frames: usize) -> Vec<f32> {
    let mut lead = vec![0.0f32; frames * DANCER_DIMS];
    for f in 0..frames {
        let heading = 0.01 * f as f32;
        let (s, c) = heading.sin_cos();
        let root = [0.5 * (1.0 - c), 0.9, 0.5 * s];
        for (j, p) in walker(0.0, 0.0).iter().enumerate() {
            let local = [p[0], p[1], p[2]];
            let world = [root[0] + c * local[0] + s * local[2], local[1], root[2] - s * local[0] + c * local[2]];
            lead[f * DANCER_DIMS + 3 * j..f * DANCER_DIMS + 3 * j + 3].copy_from_slice(&world);
        }
        lead[f * DANCER_DIMS + 140] = 0.3; // a rotation value, to see it survive
    }
    lead
}

#[test]
fn reactive_mode_keeps_the_given_lead_on_every_frame() {
    let frames = 400; // 5 windows
    let lead = turning_lead(frames);
    let constraints = Constraints { prefix: None, lead: Some(lead.clone()) };
    let motion = run(&mut FakeDenoiser::new(DIMS), frames, &settings(4, 2.0), &constraints, 5);
    let mut worst = 0.0f32;
    for f in 0..frames {
        for d in 0..DANCER_DIMS {
            worst = worst.max((motion[f * PAIR_DIMS + d] - lead[f * DANCER_DIMS + d]).abs());
        }
    }
    assert!(worst < 1e-4, "lead deviates by {worst}");
}

#[test]
fn prefix_continuation_keeps_the_given_frames() {
    let prefix_frames = 40;
    let lead = turning_lead(prefix_frames);
    let mut prefix = vec![0.0f32; prefix_frames * PAIR_DIMS];
    for f in 0..prefix_frames {
        prefix[f * PAIR_DIMS..f * PAIR_DIMS + DANCER_DIMS]
            .copy_from_slice(&lead[f * DANCER_DIMS..(f + 1) * DANCER_DIMS]);
        prefix[f * PAIR_DIMS + DANCER_DIMS..(f + 1) * PAIR_DIMS].fill(0.25);
    }
    let constraints = Constraints { prefix: Some(prefix.clone()), lead: None };
    let frames = WINDOW_FRAMES + OVERLAP_FRAMES + 10; // three windows
    let motion = run(&mut FakeDenoiser::new(DIMS), frames, &settings(4, 2.0), &constraints, 6);
    let worst = motion[..prefix.len()].iter().zip(&prefix).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(worst < 1e-5, "prefix deviates by {worst}");
    assert!(motion[prefix.len()..].iter().any(|&v| v != 0.25), "the rest is generated");
}
