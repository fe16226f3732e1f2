//! Synthetic WAV files for the decoder tests, with `hound`.

use std::io::Cursor;

use hound::{SampleFormat, WavSpec, WavWriter};

/// Sample encodings of [`wav_bytes`]: unsigned 8-bit, signed 16/24/32-bit PCM, 32-bit float.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WavFormat {
    U8,
    S16,
    S24,
    S32,
    F32,
}

/// A RIFF/WAVE file of `interleaved` frames (each `channels` samples in −1…1) at `rate` Hz.
///
/// Samples are clamped to −1…1, then encoded as: u8 `round(127·s + 128)`; s16 `round(32767·s)`;
/// s24 `round(8388607·s)` (3 bytes); s32 `round(2147483647·s)` (in f64); f32 as is. All little
/// endian.
///
/// Layout (hound's): up to 16 bits and 2 channels, the canonical 44-byte header
/// (`RIFF` size at 4, `fmt ` of 16 bytes with format tag 1, `data` size at 40, samples from 44);
/// otherwise a 68-byte header whose `fmt ` is `WAVE_FORMAT_EXTENSIBLE` (40 bytes; PCM or IEEE
/// float sub-format). In both the `data` chunk comes last: the samples are the file's last
/// `interleaved.len() × bytes per sample` bytes.
///
/// # Panics
/// If `interleaved.len()` is not a multiple of `channels`.
pub fn wav_bytes(format: WavFormat, rate: u32, channels: u16, interleaved: &[f32]) -> Vec<u8> {
    let (bits_per_sample, sample_format) = match format {
        WavFormat::U8 => (8, SampleFormat::Int),
        WavFormat::S16 => (16, SampleFormat::Int),
        WavFormat::S24 => (24, SampleFormat::Int),
        WavFormat::S32 => (32, SampleFormat::Int),
        WavFormat::F32 => (32, SampleFormat::Float),
    };
    let spec = WavSpec { channels, sample_rate: rate, bits_per_sample, sample_format };
    let mut file = Cursor::new(Vec::new());
    let mut writer = WavWriter::new(&mut file, spec).expect("hound writes this spec");
    for &sample in interleaved {
        let s = sample.clamp(-1.0, 1.0);
        let written = match format {
            // hound takes 8-bit samples signed and stores them offset by 128.
            WavFormat::U8 => writer.write_sample((((s * 127.0) + 128.0).round() as u8 as i16 - 128) as i8),
            WavFormat::S16 => writer.write_sample((s * 32767.0).round() as i16),
            WavFormat::S24 => writer.write_sample((s * 8_388_607.0).round() as i32),
            WavFormat::S32 => writer.write_sample((s as f64 * 2_147_483_647.0).round() as i32),
            WavFormat::F32 => writer.write_sample(s),
        };
        written.expect("writing to memory");
    }
    writer.finalize().unwrap_or_else(|e| panic!("{} samples for {channels} channels: {e}", interleaved.len()));
    file.into_inner()
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLES: [f32; 6] = [0.0, 0.5, -0.5, 1.0, -1.0, 2.0];

    fn data(file: &[u8], format: WavFormat) -> &[u8] {
        let width = match format {
            WavFormat::U8 => 1,
            WavFormat::S16 => 2,
            WavFormat::S24 => 3,
            WavFormat::S32 | WavFormat::F32 => 4,
        };
        &file[file.len() - width * SAMPLES.len()..]
    }

    #[test]
    fn samples_are_encoded_little_endian_after_clamping() {
        let expect: [(WavFormat, Vec<u8>); 5] = [
            (WavFormat::U8, vec![128, 192, 65, 255, 1, 255]),
            (
                WavFormat::S16,
                [0i16, 16384, -16384, 32767, -32767, 32767].iter().flat_map(|v| v.to_le_bytes()).collect(),
            ),
            (
                WavFormat::S24,
                [0i32, 4_194_304, -4_194_304, 8_388_607, -8_388_607, 8_388_607]
                    .iter()
                    .flat_map(|v| v.to_le_bytes()[..3].to_vec())
                    .collect(),
            ),
            (
                WavFormat::S32,
                [0i32, 1_073_741_824, -1_073_741_824, i32::MAX, -i32::MAX, i32::MAX]
                    .iter()
                    .flat_map(|v| v.to_le_bytes())
                    .collect(),
            ),
            (WavFormat::F32, [0.0f32, 0.5, -0.5, 1.0, -1.0, 1.0].iter().flat_map(|v| v.to_le_bytes()).collect()),
        ];
        for (format, bytes) in expect {
            for channels in [1u16, 2, 6] {
                let file = wav_bytes(format, 22_050, channels, &SAMPLES);
                assert_eq!(data(&file, format), bytes, "{format:?} ×{channels}");
            }
        }
    }

    #[test]
    fn the_header_is_the_canonical_44_bytes_up_to_16_bits_stereo() {
        for (format, channels) in [(WavFormat::U8, 1u16), (WavFormat::S16, 1), (WavFormat::S16, 2)] {
            let file = wav_bytes(format, 8_000, channels, &SAMPLES);
            let data_len = file.len() as u32 - 44;
            assert_eq!(&file[..4], b"RIFF");
            assert_eq!(file[4..8], (36 + data_len).to_le_bytes());
            assert_eq!(&file[8..16], b"WAVEfmt ");
            assert_eq!(file[16..20], 16u32.to_le_bytes());
            assert_eq!(file[20..22], 1u16.to_le_bytes(), "PCM");
            assert_eq!(file[22..24], channels.to_le_bytes());
            assert_eq!(file[24..28], 8_000u32.to_le_bytes());
            assert_eq!(&file[36..40], b"data");
            assert_eq!(file[40..44], data_len.to_le_bytes());
        }
    }

    #[test]
    fn hound_reads_back_what_was_written() {
        for format in [WavFormat::U8, WavFormat::S16, WavFormat::S24, WavFormat::S32, WavFormat::F32] {
            for channels in [1u16, 2, 6] {
                let file = wav_bytes(format, 48_000, channels, &SAMPLES);
                let reader = hound::WavReader::new(&file[..]).unwrap();
                let spec = reader.spec();
                assert_eq!((spec.channels, spec.sample_rate), (channels, 48_000), "{format:?}");
                assert_eq!(reader.len() as usize, SAMPLES.len(), "{format:?} ×{channels}");
            }
        }
    }
}
