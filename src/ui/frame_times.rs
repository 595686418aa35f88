//! The frame-time history both panels plot.

use crate::bench::percentile;
use std::collections::VecDeque;

/// The last frame times (ms), for the plot, mean and p99.
#[derive(Clone, Debug)]
pub struct FrameTimes {
    times: VecDeque<f32>,
    cap: usize,
}

impl FrameTimes {
    /// Keep the last `cap` frames.
    pub fn new(cap: usize) -> Self {
        Self {
            times: VecDeque::with_capacity(cap),
            cap: cap.max(1),
        }
    }

    /// Add one frame time, milliseconds.
    pub fn push(&mut self, ms: f32) {
        if self.times.len() == self.cap {
            self.times.pop_front();
        }
        self.times.push_back(ms);
    }

    /// The newest frame time, ms (0 when empty).
    pub fn last_ms(&self) -> f32 {
        self.times.back().copied().unwrap_or(0.0)
    }

    /// Mean of the kept frames, ms (0 when empty).
    pub fn mean(&self) -> f32 {
        if self.times.is_empty() {
            return 0.0;
        }
        self.times.iter().sum::<f32>() / self.times.len() as f32
    }

    /// 99th percentile of the kept frames, ms (nearest rank, as the benchmarks
    /// report it: [`crate::bench::percentile`]; 0 when empty).
    pub fn p99(&self) -> f32 {
        let v: Vec<f64> = self.times.iter().map(|&t| t as f64).collect();
        percentile(&v, 99.0) as f32
    }

    /// The kept frames, oldest first.
    pub fn iter(&self) -> impl Iterator<Item = f32> + '_ {
        self.times.iter().copied()
    }
}

/// Frame times as a line plot (egui_plot), with the p99 as a horizontal line.
pub(crate) fn frame_plot(ui: &mut egui::Ui, t: &FrameTimes) {
    use egui_plot::{HLine, Line, Plot, PlotPoints};
    let pts: PlotPoints = t
        .iter()
        .enumerate()
        .map(|(i, ms)| [i as f64, ms as f64])
        .collect();
    Plot::new("frame_times")
        .height(70.0)
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
        .show_x(false)
        .include_y(0.0)
        .y_axis_label("ms")
        .show(ui, |p| {
            p.line(Line::new("frame ms", pts).color(egui::Color32::LIGHT_GREEN));
            p.hline(HLine::new("p99", t.p99() as f64).color(egui::Color32::from_rgb(200, 120, 60)));
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_times_keep_the_last_frames() {
        let mut t = FrameTimes::new(100);
        assert_eq!((t.mean(), t.p99()), (0.0, 0.0));
        for i in 0..250 {
            t.push(i as f32);
        }
        assert_eq!(t.iter().count(), 100);
        assert_eq!(t.iter().next(), Some(150.0));
        assert_eq!(t.mean(), 199.5);
        assert_eq!(t.p99(), 248.0);
    }
}
