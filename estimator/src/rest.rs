//! Rest windows of any IMU recording, without a hill or a jump: where the sensor lies still.
//!
//! At rest the gyro reads its bias plus white noise and the accelerometer reads gravity plus
//! its bias and noise. Over a window of [`RestSettings::window_s`] a sample is at rest when
//! every gyro axis and the accelerometer's norm vary by no more than
//! [`RestSettings::noise_factor`] times their own white noise (found from the whole recording,
//! which motion does not inflate: see `estimate::noise`), and the accelerometer's mean norm is
//! within [`RestSettings::gravity_tolerance`] of gravity. The test is on the spread, not on the
//! gyro's level, so a bias of any size is allowed. Runs of rest samples at least
//! [`RestSettings::min_duration_s`] long are the windows.

use crate::estimate::white_noise_std;
use crate::sim::GRAVITY;

/// Thresholds of the rest detector.
#[derive(Debug, Clone, PartialEq)]
pub struct RestSettings {
    /// Length of the window a sample's spread is taken over, s. Default 0.5.
    pub window_s: f64,
    /// A quiet window's standard deviation, in units of the white noise. Default 3.
    pub noise_factor: f64,
    /// Largest difference of the accelerometer's mean norm from gravity, m/s². Default 0.3.
    pub gravity_tolerance: f64,
    /// Shortest rest window, s. Default 1.
    pub min_duration_s: f64,
}

impl Default for RestSettings {
    fn default() -> Self {
        Self {
            window_s: 0.5,
            noise_factor: 3.0,
            gravity_tolerance: 0.3,
            min_duration_s: 1.0,
        }
    }
}

/// The rest windows `[start, end]` of a recording (times in s), in order.
pub fn rest_windows(
    time: &[f64],
    gyro: &[[f64; 3]],
    acc: &[[f64; 3]],
    settings: &RestSettings,
) -> Vec<(f64, f64)> {
    let n = time.len();
    if n < 3 {
        return Vec::new();
    }
    let norm: Vec<f64> = acc
        .iter()
        .map(|a| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt())
        .collect();
    // White noise of each series (all samples), with a floor for a quantised, silent channel.
    let noise = |value: &dyn Fn(usize) -> f64| {
        white_noise_std(time, value, |_| true)
            .unwrap_or(0.0)
            .max(1e-9)
    };
    let gyro_noise: [f64; 3] = std::array::from_fn(|a| noise(&|k| gyro[k][a]));
    let acc_noise = noise(&|k| norm[k]);
    let rate = (n - 1) as f64 / (time[n - 1] - time[0]).max(f64::MIN_POSITIVE);
    let half = ((settings.window_s * rate / 2.0).round() as usize).max(1);
    // Windowed spread by running sums.
    let series: Vec<Box<dyn Fn(usize) -> f64 + '_>> = vec![
        Box::new(|k| gyro[k][0]),
        Box::new(|k| gyro[k][1]),
        Box::new(|k| gyro[k][2]),
        Box::new(|k| norm[k]),
    ];
    let limits =
        [gyro_noise[0], gyro_noise[1], gyro_noise[2], acc_noise].map(|s| settings.noise_factor * s);
    let mut quiet = vec![true; n];
    let mut mean_norm = vec![0.0; n];
    for (c, value) in series.iter().enumerate() {
        let mut sum = vec![0.0; n + 1];
        let mut sum2 = vec![0.0; n + 1];
        for k in 0..n {
            let v = value(k);
            sum[k + 1] = sum[k] + v;
            sum2[k + 1] = sum2[k] + v * v;
        }
        for k in 0..n {
            let (a, b) = (k.saturating_sub(half), (k + half + 1).min(n));
            let m = (b - a) as f64;
            let mean = (sum[b] - sum[a]) / m;
            let var = ((sum2[b] - sum2[a]) / m - mean * mean).max(0.0);
            quiet[k] &= var.sqrt() <= limits[c];
            if c == 3 {
                mean_norm[k] = mean;
            }
        }
    }
    for k in 0..n {
        quiet[k] &= (mean_norm[k] - GRAVITY).abs() <= settings.gravity_tolerance;
    }
    let mut windows = Vec::new();
    let mut k = 0;
    while k < n {
        if !quiet[k] {
            k += 1;
            continue;
        }
        let start = k;
        while k < n && quiet[k] {
            k += 1;
        }
        let (t0, t1) = (time[start], time[k - 1]);
        if t1 - t0 >= settings.min_duration_s {
            windows.push((t0, t1));
        }
    }
    windows
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{JumpConfig, Side, simulate};

    /// On simulated jumps the rest windows found are inside the true static windows and cover
    /// most of them; nothing of the motion is taken for rest.
    #[test]
    fn the_static_windows_of_simulated_jumps_are_found() {
        for seed in [1, 2, 3] {
            let jump = simulate(&JumpConfig::paper_like(Side::Left, seed)).unwrap();
            let found = rest_windows(
                &jump.time,
                &jump.gyro,
                &jump.accel,
                &RestSettings::default(),
            );
            let truth = &jump.phases.static_windows;
            assert!(!found.is_empty(), "seed {seed}");
            let half_window = 0.25;
            for w in &found {
                assert!(
                    truth
                        .iter()
                        .any(|t| w.0 >= t.0 - half_window && w.1 <= t.1 + half_window),
                    "seed {seed}: {w:?} is not inside {truth:?}"
                );
            }
            // The long rest on the ground at the end is found nearly whole.
            let last = truth.last().unwrap();
            let end = *jump.time.last().unwrap();
            let covered: f64 = found
                .iter()
                .map(|w| (w.1.min(last.1.min(end)) - w.0.max(last.0)).max(0.0))
                .sum();
            let length = last.1.min(end) - last.0;
            assert!(
                covered > 0.9 * length,
                "seed {seed}: {covered} of {length} s"
            );
        }
    }
}
