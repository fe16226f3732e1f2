//! One generation on a worker thread: decode → crop → features → sampler → motion decode →
//! loop (when asked) → contact clean-up, reporting [`Progress`] as it goes.

use std::sync::Arc;

use duodance_audio::{constants::SAMPLE_RATE, Analysis, DecodeLimits, Decoder};
use duodance_inference::{sample_song, Denoiser, Model, SampleError, SeededNoise, StepHooks};
use duodance_motion::representation::{decode_dancer, RotationSource, DANCER_DIMS, PAIR_DIMS};
use duodance_motion::{Dance, GenerationInfo, MusicInfo};
use tokio_util::sync::CancellationToken;

use crate::error::GenerateError;
use crate::given::GivenMotion;
use crate::request::ResolvedRequest;

/// Most windows per denoiser call: bounds the batch buffers (`rows × 150 × 524` f32, 0.3 MB per
/// row, and as many copies of the null audio context: 675 KiB per row for the default model)
/// while keeping calls large enough to use the cores well.
pub const MAX_BATCH_ROWS: usize = 16;

/// Progress of one generation, reported from the worker thread.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Progress {
    /// Audio decoded and features computed.
    FeaturesReady,
    /// Denoising step `step` of `of` finished (1-based).
    Denoising { step: u32, of: u32 },
    /// Motion decoded; the result is about to be returned.
    Done,
}

/// Called from a worker thread; must be cheap and must not block.
pub type ProgressFn = Arc<dyn Fn(Progress) + Send + Sync>;

/// What a worker thread owns for one model: its denoiser (ONNX Runtime sessions) and how it
/// decodes uploads.
pub(crate) struct Worker<'a> {
    pub denoiser: &'a mut dyn Denoiser,
    pub decoder: &'a Decoder,
    /// Longest audio accepted after decoding, seconds.
    pub max_audio_s: f32,
}

/// What one generation reads: the model, the upload, the resolved request and the motion it
/// keeps, and how it reports and is stopped.
pub(crate) struct JobInput<'a> {
    pub model: &'a Model,
    pub audio: &'a [u8],
    pub request: &'a ResolvedRequest,
    pub motion: &'a GivenMotion,
    pub progress: &'a ProgressFn,
    pub cancel: &'a CancellationToken,
}

impl JobInput<'_> {
    /// Frames of the prefix dance the new dance starts with (0 without one): kept by the
    /// sampler and left alone by the clean-up.
    fn prefix_frames(&self) -> usize {
        self.motion.prefix_frames(self.request.options().prefix_s)
    }
}

/// One generation, on a worker thread: decode → crop → features → [`sample_dance`] → beat sync →
/// clean-up.
pub(crate) fn generate(worker: Worker<'_>, job: JobInput<'_>) -> Result<Dance, GenerateError> {
    let limits = DecodeLimits { max_duration_s: worker.max_audio_s, ..DecodeLimits::default() };
    let decoded = worker.decoder.decode(job.audio, &limits)?;
    let samples = crop(&decoded.samples_15360, job.request)?;
    let analysis = Analysis::new(samples);
    let features = analysis.features(&job.model.feature_set);
    let beats = analysis.beats();
    (job.progress)(Progress::FeaturesReady);
    let music = MusicInfo {
        tempo_bpm: beats.tempo_bpm as f32,
        beats_s: beats.beats_s.iter().map(|&b| b as f32).collect(),
        duration_s: samples.len() as f32 / SAMPLE_RATE as f32,
    };
    let mut dance = Dance { warnings: decoded.warnings, ..sample_dance(worker.denoiser, &features.data, music, &job)? };
    // A given lead comes back exactly as sent, so neither dancer's timing is moved.
    if job.request.beat_sync() && job.motion.lead.is_none() {
        duodance_motion::beat_sync::sync_to_beats(&mut dance, &beats.beats_s, job.prefix_frames());
    }
    // Closed before the clean-up, which then cleans the closed motion; the seam is eased again
    // for what the clean-up changed, and measured, after it.
    if job.request.loop_dance() {
        duodance_motion::looping::prepare_loop(&mut dance);
    }
    if job.request.cleanup() {
        duodance_motion::cleanup::clean(&mut dance, job.motion.lead.is_some(), job.prefix_frames());
    }
    duodance_motion::looping::finish_loop(&mut dance);
    (job.progress)(Progress::Done);
    Ok(dance)
}

/// Audio features (raw `[F, A]`) → the dance: the sampler with the given motion kept, then
/// both dancers decoded and put in the given motion's frame (a given lead exactly as sent). Everything of a generation after the audio front end, on any
/// [`Denoiser`].
pub(crate) fn sample_dance(
    denoiser: &mut dyn Denoiser,
    features: &[f32],
    music: MusicInfo,
    job: &JobInput<'_>,
) -> Result<Dance, GenerateError> {
    let (model, request) = (job.model, job.request);
    let on_step = |step, of| (job.progress)(Progress::Denoising { step, of });
    let is_canceled = || job.cancel.is_cancelled();
    let output = sample_song(
        denoiser,
        features,
        &model.normalizer,
        &model.manifest.diffusion.alphas_cumprod,
        &request.settings,
        &job.motion.constraints(job.prefix_frames()),
        &mut SeededNoise::new(request.options().seed),
        &StepHooks { on_step: &on_step, is_canceled: &is_canceled },
    )
    .map_err(|e| match e {
        SampleError::Canceled => GenerateError::Canceled,
        other => GenerateError::Internal(other.to_string()),
    })?;

    let decode = |offset: usize, skeleton| {
        decode_dancer(&output.motion, PAIR_DIMS, offset, skeleton, RotationSource::default())
            .map_err(|e| GenerateError::Internal(format!("decoding the motion: {e}")))
    };
    let mut dance = Dance {
        fps: model.manifest.motion.fps as f32,
        lead: decode(0, &model.skeleton.lead)?,
        follow: decode(DANCER_DIMS, &model.skeleton.follow)?,
        music,
        generation: GenerationInfo {
            model: request.model().name.clone(),
            model_version: model.manifest.version.clone(),
            seed: request.options().seed,
            steps: request.settings.steps,
            eta: request.settings.eta,
            guidance: request.settings.guidance,
            early_guidance: request.settings.early_guidance,
            beat_sync: None,
            cleanup: None,
            looped: None,
        },
        warnings: Vec::new(),
    };
    job.motion.restore(&mut dance, job.prefix_frames());
    Ok(dance)
}

/// The samples of `[start_s, start_s + duration_s)`; at least one second must remain.
fn crop<'a>(samples: &'a [f32], request: &ResolvedRequest) -> Result<&'a [f32], GenerateError> {
    let rate = SAMPLE_RATE as f64;
    let start_s = request.start_s();
    // In f64 and compared before converting, so any finite time (1e15 s included) is a clean
    // error rather than an index past the song.
    let start_sample = (f64::from(start_s) * rate).round();
    let start = if start_sample < samples.len() as f64 { start_sample as usize } else { samples.len() };
    let end = request
        .options()
        .duration_s
        .map_or(samples.len() as f64, |d| start as f64 + (f64::from(d) * rate).round())
        .min(samples.len() as f64) as usize;
    if end.saturating_sub(start) < SAMPLE_RATE as usize {
        return Err(GenerateError::invalid(
            if start >= samples.len() { "start_s" } else { "duration_s" },
            format!(
                "less than 1 s of audio from {:.2} s (the song lasts {:.2} s)",
                start_s,
                samples.len() as f64 / rate
            ),
        ));
    }
    Ok(&samples[start..end])
}

#[cfg(test)]
mod tests {
    use crate::given::GivenMotion;
    use crate::request::GenerateOptions;
    use crate::testing::{elsewhere, farthest, given, FakeRun};

    #[test]
    fn a_given_lead_comes_back_exactly_and_only_the_follow_is_generated_beside_it() {
        let run = FakeRun::new();
        let free = run.dance_with(1, &GivenMotion::default(), None);
        let lead = given(&elsewhere(&free));
        let motion = GivenMotion { lead: Some(lead.clone()), prefix: None };
        let (a, b) = (run.dance_with(2, &motion, None), run.dance_with(3, &motion, None));
        for reactive in [&a, &b] {
            assert!(reactive.lead == lead.dance.lead, "the lead must come back as it was sent");
            // The follow dances in the caller's frame, beside the lead (4.7 m from the origin).
            let apart = farthest(&reactive.follow.positions[..1], &reactive.lead.positions[..1]);
            assert!(apart < 2.0, "the follow's pelvis is {apart} m from the lead's");
        }
        assert!(farthest(&a.follow.positions, &b.follow.positions) > 0.05, "the follow must depend on the seed");
        let again = run.dance_with(2, &motion, None);
        assert_eq!(serde_json::to_vec(&again).unwrap(), serde_json::to_vec(&a).unwrap());
    }

    #[test]
    fn a_prefix_reappears_where_it_was_at_the_start_of_the_continuation() {
        let run = FakeRun::new();
        let before = elsewhere(&run.dance_with(1, &GivenMotion::default(), None));
        let motion = GivenMotion { lead: None, prefix: Some(given(&before)) };
        let after = run.dance_with(4, &motion, Some(2.0));
        // The last 2 s = 60 frames of the 211, where the given dance has them.
        for (kept, continued) in [(&before.lead, &after.lead), (&before.follow, &after.follow)] {
            let worst = farthest(&continued.positions[..60 * 22], &kept.positions[151 * 22..]);
            assert!(worst < 1e-3, "the prefix moved by {worst} m");
        }
        let after_default = run.dance_with(4, &motion, None);
        let worst = farthest(&after_default.lead.positions[..30 * 22], &before.lead.positions[181 * 22..]);
        assert!(worst < 1e-3, "the default keeps the last second");
        assert!(
            farthest(&after_default.lead.positions[30 * 22..60 * 22], &after.lead.positions[30 * 22..60 * 22]) > 0.01
        );
    }

    #[test]
    fn times_past_the_song_are_clean_errors() {
        let run = FakeRun::new();
        let samples = vec![0.0f32; 2 * duodance_audio::constants::SAMPLE_RATE as usize];
        // Finite times far past the song (1.3e15 s once indexed past the samples and panicked).
        for (start_s, duration_s, ok) in [
            (1.5, None, false),
            (1.3e15, None, false),
            (f32::MAX, None, false),
            (1.2, Some(1.0), false),
            (0.5, Some(f32::MAX), true),
            (1.0, None, true),
        ] {
            let options = GenerateOptions { start_s: Some(start_s), duration_s, ..Default::default() };
            let request = run.resolve(options, &GivenMotion::default());
            let cropped = super::crop(&samples, &request);
            assert_eq!(cropped.is_ok(), ok, "start {start_s}, duration {duration_s:?}: {cropped:?}");
            if let Err(e) = cropped {
                assert!(
                    matches!(e, crate::GenerateError::InvalidParameter { name: "start_s" | "duration_s", .. }),
                    "{e:?}"
                );
            }
        }
    }
}
