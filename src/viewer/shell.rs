//! The one winit application both viewers run in: it owns the event loop's side of
//! things (window creation on resume, egui's share of each event, resize, redraw,
//! exit on close or error) and hands the rest to a [`Mode`] (the terrain viewer, the
//! 2D tile viewer).

use super::window::WindowGpu;
use super::ViewerError;
use winit::application::ApplicationHandler;
use winit::event::{DeviceEvent, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::window::WindowId;

/// What a viewer adds to the shell.
pub(crate) trait Mode {
    /// Open the window and the mode's GPU resources (once, on the first resume).
    fn open(&mut self, el: &ActiveEventLoop) -> Result<(), ViewerError>;
    /// The window, once open.
    fn window(&mut self) -> Option<&mut WindowGpu>;
    /// Draw one frame; `true` when the run is over (`--frames` reached).
    fn frame(&mut self) -> bool;
    /// An error that ends the run (set by `frame`).
    fn take_error(&mut self) -> Option<ViewerError>;
    /// A window event other than close, resize and redraw; `ui` is true when the
    /// egui panel consumed it (a click on the panel must not reach the scene).
    fn event(&mut self, event: WindowEvent, ui: bool);
    /// Raw mouse motion in device units (mouse look).
    fn mouse_motion(&mut self, _dx: f64, _dy: f64) {}
}

struct Shell<M> {
    mode: M,
    error: Option<ViewerError>,
}

impl<M: Mode> ApplicationHandler for Shell<M> {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.mode.window().is_some() {
            return;
        }
        match self.mode.open(el) {
            Ok(()) => {
                if let Some(w) = self.mode.window() {
                    w.window.request_redraw();
                }
            }
            Err(e) => {
                self.error = Some(e);
                el.exit();
            }
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let ui = match self.mode.window() {
            Some(w) => w.egui_state.on_window_event(&w.window, &event).consumed,
            None => false,
        };
        match event {
            WindowEvent::CloseRequested => el.exit(),
            WindowEvent::Resized(size) => {
                if let Some(w) = self.mode.window() {
                    w.resize(size.width, size.height);
                }
            }
            WindowEvent::RedrawRequested => {
                let last = self.mode.frame();
                if let Some(e) = self.mode.take_error() {
                    self.error = Some(e);
                    el.exit();
                } else if last {
                    el.exit();
                }
            }
            other => self.mode.event(other, ui),
        }
    }

    fn device_event(
        &mut self,
        _el: &ActiveEventLoop,
        _id: winit::event::DeviceId,
        event: DeviceEvent,
    ) {
        if let DeviceEvent::MouseMotion { delta } = event {
            self.mode.mouse_motion(delta.0, delta.1);
        }
    }

    fn about_to_wait(&mut self, _el: &ActiveEventLoop) {
        if let Some(w) = self.mode.window() {
            w.window.request_redraw();
        }
    }
}

/// Run `mode` until its window closes, its frames are drawn or it fails; the mode is
/// returned for inspection.
pub(crate) fn run_mode<M: Mode>(mode: M) -> Result<M, ViewerError> {
    let event_loop = EventLoop::new().map_err(|e| ViewerError::Display(e.to_string()))?;
    event_loop.set_control_flow(ControlFlow::Poll);
    let mut shell = Shell { mode, error: None };
    event_loop
        .run_app(&mut shell)
        .map_err(|e| ViewerError::Display(e.to_string()))?;
    match shell.error {
        Some(e) => Err(e),
        None => Ok(shell.mode),
    }
}
