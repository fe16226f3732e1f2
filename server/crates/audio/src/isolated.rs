//! Decoding in a child process whose address space is bounded by the upload's size.
//!
//! [`decode`](fn@crate::decode) never panics, and [`container_bounds`](crate::container_bounds)
//! refuses the header counts known to drive huge preallocations. But a decoder library may have
//! allocation paths nobody has found yet, and in Rust an allocation failure aborts the whole
//! process — every job in flight with it — where no `catch_unwind` reaches. So the service
//! decodes each upload in a child (`duodance decode-worker`) limited by `RLIMIT_AS` to
//! [`address_space_bytes`]: whatever a hostile file asks for, the worst case is that child's death,
//! reported as a `corrupt` upload (a 422), and a wall-clock limit kills a child that hangs.
//!
//! Protocol: the parent writes the upload to the child's stdin and closes it; the child answers
//! on stdout with `OK_MAGIC`, one JSON line of `ChildHeader`, then the samples as f32 LE, or
//! with `ERR_MAGIC` and one JSON line of the [`AudioError`].

use std::ffi::OsString;
use std::io::{Read, Write};
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use crate::constants::SAMPLE_RATE;
use crate::{decode, AudioError, DecodeLimits, DecodedAudio, SourceInfo};

const OK_MAGIC: &[u8] = b"DUODANCE-DECODED\n";
const ERR_MAGIC: &[u8] = b"DUODANCE-REFUSED\n";

/// Address space a decode child may use: a fixed base for the program itself (its mappings,
/// stack and allocator arenas), 8 bytes per upload byte (the upload and the demuxer's copies of
/// it), and 16 bytes per output sample of the longest accepted song (the 15,360 Hz f32 samples,
/// twice over for the buffer's growth, and the resampler's input of one packet).
pub fn address_space_bytes(upload_bytes: usize, limits: &DecodeLimits) -> u64 {
    const BASE_BYTES: u64 = 512 << 20;
    let samples = (f64::from(limits.max_duration_s.max(0.0)) * f64::from(SAMPLE_RATE)) as u64;
    BASE_BYTES + 8 * upload_bytes as u64 + 16 * samples
}

/// Where audio is decoded.
#[derive(Debug, Clone, Default)]
pub enum Decoder {
    /// In this process (tests, the command line: a crash there ends only that one command).
    #[default]
    InProcess,
    /// In a bounded child process, for a service that must outlive any upload.
    Child(ChildDecoder),
}

impl Decoder {
    pub fn decode(&self, bytes: &[u8], limits: &DecodeLimits) -> Result<DecodedAudio, AudioError> {
        match self {
            Decoder::InProcess => decode(bytes, limits),
            Decoder::Child(child) => child.decode(bytes, limits),
        }
    }
}

/// How to start a decode child: `program args… --max-duration-s S --min-duration-s S
/// --address-space-bytes N`, which must end in [`serve_child`].
#[derive(Debug, Clone)]
pub struct ChildDecoder {
    pub program: PathBuf,
    pub args: Vec<OsString>,
    /// A child still running after this long is killed and the upload refused.
    pub timeout: Duration,
}

/// What the child sends before the samples.
#[derive(serde::Serialize, serde::Deserialize)]
struct ChildHeader {
    source: SourceInfo,
    warnings: Vec<String>,
    samples: usize,
}

impl ChildDecoder {
    /// The running program itself with `args` (e.g. `["decode-worker"]`).
    pub fn current_exe(args: &[&str], timeout: Duration) -> std::io::Result<Self> {
        Ok(Self { program: std::env::current_exe()?, args: args.iter().map(OsString::from).collect(), timeout })
    }

    pub fn decode(&self, bytes: &[u8], limits: &DecodeLimits) -> Result<DecodedAudio, AudioError> {
        if bytes.is_empty() {
            return Err(AudioError::Empty);
        }
        let failed = |why: String| AudioError::Corrupt { detail: why };
        let mut child = Command::new(&self.program)
            .args(&self.args)
            .arg("--max-duration-s")
            .arg(limits.max_duration_s.to_string())
            .arg("--min-duration-s")
            .arg(limits.min_duration_s.to_string())
            .arg("--address-space-bytes")
            .arg(address_space_bytes(bytes.len(), limits).to_string())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            // Its own process group, so a timeout kills whatever it started too (a process left
            // holding the pipe would keep the read below waiting).
            .process_group(0)
            .spawn()
            // Not the upload's fault, but nothing else can be said to the client either.
            .map_err(|e| failed(format!("the decoder could not start: {e}")))?;
        let (Some(mut stdin), Some(stdout)) = (child.stdin.take(), child.stdout.take()) else {
            let _ = child.kill();
            return Err(failed("the decoder's pipes are missing".into()));
        };
        // Samples of the longest accepted song, plus the header.
        let most_bytes =
            (f64::from(limits.max_duration_s.max(0.0)) * f64::from(SAMPLE_RATE) + f64::from(SAMPLE_RATE)) as u64 * 4
                + (1 << 20);
        let deadline = Instant::now() + self.timeout;
        let (output, status) = std::thread::scope(|scope| {
            scope.spawn(move || {
                // A child that dies early closes the pipe: the write error is expected then.
                let _ = stdin.write_all(bytes);
            });
            let watchdog = scope.spawn(|| wait_until(&mut child, deadline));
            let mut output = Vec::new();
            let read = stdout.take(most_bytes + 1).read_to_end(&mut output);
            (read.map(|_| output), watchdog.join())
        });
        let status = match status {
            Ok(Ok(status)) => status,
            _ => return Err(failed("the decoder could not be waited for".into())),
        };
        let output = output.map_err(|e| failed(format!("reading the decoder's answer: {e}")))?;
        if output.len() as u64 > most_bytes {
            return Err(failed("the decoder answered more than the longest song holds".into()));
        }
        parse_answer(&output, status, self.timeout)
    }
}

/// Waits for the child; kills its process group at `deadline`.
fn wait_until(child: &mut std::process::Child, deadline: Instant) -> std::io::Result<(ExitStatus, bool)> {
    loop {
        if let Some(status) = child.try_wait()? {
            return Ok((status, false));
        }
        if Instant::now() >= deadline {
            // SAFETY: kill only sends a signal; the group is the child's own (`process_group(0)`).
            unsafe { libc::kill(-(child.id() as libc::pid_t), libc::SIGKILL) };
            return Ok((child.wait()?, true));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn parse_answer(
    output: &[u8],
    (status, killed): (ExitStatus, bool),
    timeout: Duration,
) -> Result<DecodedAudio, AudioError> {
    let corrupt = |detail: String| AudioError::Corrupt { detail };
    if killed {
        return Err(corrupt(format!("decoding took longer than {} s", timeout.as_secs())));
    }
    let line_end = |body: &[u8]| body.iter().position(|&b| b == b'\n');
    if let Some(body) = output.strip_prefix(ERR_MAGIC) {
        let line = &body[..line_end(body).unwrap_or(body.len())];
        return Err(
            serde_json::from_slice(line).unwrap_or_else(|e| corrupt(format!("the decoder's error is unreadable: {e}")))
        );
    }
    let Some(body) = output.strip_prefix(OK_MAGIC).filter(|_| status.success()) else {
        return Err(corrupt(match status.code() {
            // Killed by a signal: SIGABRT of a refused allocation, SIGSEGV of a stack overflow.
            None => "decoding this file needed more memory than a file of its size may use".to_string(),
            Some(code) => format!("the decoder stopped with status {code}"),
        }));
    };
    let end = line_end(body).ok_or_else(|| corrupt("the decoder's answer is cut short".into()))?;
    let header: ChildHeader = serde_json::from_slice(&body[..end])
        .map_err(|e| corrupt(format!("the decoder's answer is unreadable: {e}")))?;
    let raw = &body[end + 1..];
    if raw.len() != header.samples * 4 {
        return Err(corrupt("the decoder's samples are cut short".into()));
    }
    let samples_15360: Vec<f32> = raw.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
    let duration_s = samples_15360.len() as f64 / SAMPLE_RATE as f64;
    Ok(DecodedAudio { samples_15360, duration_s, source: header.source, warnings: header.warnings })
}

/// The child's side: caps its own address space, reads the upload from `input`, decodes it and
/// writes the answer to `output`. Returns the process exit status (0 when an answer was written,
/// a refusal included).
pub fn serve_child(
    input: &mut impl Read,
    output: &mut impl Write,
    limits: &DecodeLimits,
    address_space_bytes: u64,
) -> std::io::Result<()> {
    limit_address_space(address_space_bytes)?;
    let mut bytes = Vec::new();
    input.read_to_end(&mut bytes)?;
    match decode(&bytes, limits) {
        Ok(audio) => {
            drop(bytes);
            let header =
                ChildHeader { source: audio.source, warnings: audio.warnings, samples: audio.samples_15360.len() };
            output.write_all(OK_MAGIC)?;
            serde_json::to_writer(&mut *output, &header)?;
            output.write_all(b"\n")?;
            let raw: Vec<u8> = audio.samples_15360.iter().flat_map(|s| s.to_le_bytes()).collect();
            output.write_all(&raw)?;
        }
        Err(error) => {
            output.write_all(ERR_MAGIC)?;
            serde_json::to_writer(&mut *output, &error)?;
            output.write_all(b"\n")?;
        }
    }
    output.flush()
}

fn limit_address_space(bytes: u64) -> std::io::Result<()> {
    let limit = libc::rlimit { rlim_cur: bytes as libc::rlim_t, rlim_max: bytes as libc::rlim_t };
    // SAFETY: setrlimit reads the struct it is given and changes only this process's limits.
    if unsafe { libc::setrlimit(libc::RLIMIT_AS, &limit) } == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use duodance_error_code::ErrorCode;

    #[test]
    fn the_address_space_grows_with_the_upload_and_the_longest_song() {
        let limits = DecodeLimits { max_duration_s: 600.0, ..DecodeLimits::default() };
        let small = address_space_bytes(1 << 20, &limits);
        assert_eq!(address_space_bytes(2 << 20, &limits) - small, 8 << 20);
        assert!(small > 512 << 20 && small < 1 << 30, "{small}");
    }

    #[test]
    fn a_child_killed_by_a_signal_is_a_corrupt_upload() {
        use std::os::unix::process::ExitStatusExt;
        let aborted = ExitStatus::from_raw(libc::SIGABRT);
        let error = parse_answer(b"", (aborted, false), Duration::from_secs(1)).unwrap_err();
        assert_eq!(error.code(), ErrorCode::Corrupt);
        assert!(error.to_string().contains("more memory"), "{error}");
        let timed_out = parse_answer(b"", (ExitStatus::from_raw(libc::SIGKILL), true), Duration::from_secs(3));
        assert!(timed_out.unwrap_err().to_string().contains("longer than 3 s"));
    }

    #[test]
    fn refusals_cross_the_pipe_with_their_codes() {
        let mut output = Vec::new();
        let limits = DecodeLimits::default();
        serve_child(&mut &b"not audio at all"[..], &mut output, &limits, u64::MAX).unwrap();
        let error = parse_answer(&output, (ExitStatus::default(), false), Duration::from_secs(1)).unwrap_err();
        assert_eq!(error, AudioError::NotAudio);
    }
}
