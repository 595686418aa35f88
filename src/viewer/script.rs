//! Scripted viewer sessions (`terrane view --script FILE`): one event per line,
//! `FRAME ACTION ARGS`, applied before frame `FRAME` is simulated, through the same
//! input path as the window's events. Blank lines and lines starting with `#` are
//! skipped.
//!
//! Actions: `key NAME down|up` (winit key names: `KeyW`, `ShiftLeft`, `Home`, `F1`, …),
//! `move X Y` (window pixels), `button left|right|middle down|up`, `wheel DY` (lines),
//! `drop PATH` (open a heightmap, as dropping a file on the window), `save PATH`,
//! `undo`, `redo`, `screenshot PATH`.

use std::path::PathBuf;
use winit::keyboard::KeyCode;

/// A mouse button of a script.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScriptButton {
    /// Left: pick, paint.
    Left,
    /// Right: look.
    Right,
    /// Middle.
    Middle,
}

/// One scripted input.
#[derive(Clone, Debug, PartialEq)]
pub enum ScriptAction {
    /// A key going down or up.
    Key {
        /// The key.
        code: KeyCode,
        /// Pressed (`true`) or released.
        down: bool,
    },
    /// The pointer moved to window pixel `(x, y)`.
    Move(f64, f64),
    /// A mouse button going down or up.
    Button(ScriptButton, bool),
    /// The wheel turned by this many lines (positive: away from the user).
    Wheel(f32),
    /// Open this heightmap (as dropping the file on the window).
    Drop(PathBuf),
    /// Save the terrain to this path (its extension picks the format).
    Save(PathBuf),
    /// Undo the last stroke.
    Undo,
    /// Redo.
    Redo,
    /// Write this frame to a PNG.
    Screenshot(PathBuf),
}

/// A parsed script: actions by frame, in file order within a frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Script {
    /// `(frame, action)`, sorted by frame (stable).
    pub events: Vec<(u32, ScriptAction)>,
}

/// Why a script could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("script line {line}: {message}")]
pub struct ScriptError {
    /// 1-based line number.
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

/// The winit key code of a key name (`KeyA`…`KeyZ`, `Digit0`…`Digit9`, `F1`…`F12`,
/// `ShiftLeft`, `ControlLeft`, `Home`, `Space`, `ArrowUp`, …).
pub fn key_code(name: &str) -> Option<KeyCode> {
    use KeyCode::*;
    const LETTERS: [KeyCode; 26] = [
        KeyA, KeyB, KeyC, KeyD, KeyE, KeyF, KeyG, KeyH, KeyI, KeyJ, KeyK, KeyL, KeyM, KeyN, KeyO,
        KeyP, KeyQ, KeyR, KeyS, KeyT, KeyU, KeyV, KeyW, KeyX, KeyY, KeyZ,
    ];
    const DIGITS: [KeyCode; 10] = [
        Digit0, Digit1, Digit2, Digit3, Digit4, Digit5, Digit6, Digit7, Digit8, Digit9,
    ];
    const FS: [KeyCode; 12] = [F1, F2, F3, F4, F5, F6, F7, F8, F9, F10, F11, F12];
    if let Some(c) = name.strip_prefix("Key") {
        let b = c.as_bytes();
        if b.len() == 1 && b[0].is_ascii_uppercase() {
            return Some(LETTERS[(b[0] - b'A') as usize]);
        }
    }
    if let Some(d) = name.strip_prefix("Digit") {
        return d.parse::<usize>().ok().and_then(|i| DIGITS.get(i).copied());
    }
    if let Some(n) = name.strip_prefix('F') {
        if let Ok(i) = n.parse::<usize>() {
            return (1..=12).contains(&i).then(|| FS[i - 1]);
        }
    }
    Some(match name {
        "ShiftLeft" => ShiftLeft,
        "ShiftRight" => ShiftRight,
        "ControlLeft" => ControlLeft,
        "ControlRight" => ControlRight,
        "AltLeft" => AltLeft,
        "AltRight" => AltRight,
        "Home" => Home,
        "End" => End,
        "Space" => Space,
        "Enter" => Enter,
        "Escape" => Escape,
        "Tab" => Tab,
        "ArrowUp" => ArrowUp,
        "ArrowDown" => ArrowDown,
        "ArrowLeft" => ArrowLeft,
        "ArrowRight" => ArrowRight,
        _ => return None,
    })
}

impl Script {
    /// Parse a script's text; errors name the line.
    pub fn parse(text: &str) -> Result<Self, ScriptError> {
        let mut events = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line = raw.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let bad = |m: String| ScriptError {
                line: i + 1,
                message: m,
            };
            let mut parts = line.splitn(3, char::is_whitespace);
            let frame = parts.next().unwrap_or("");
            let frame: u32 = frame
                .parse()
                .map_err(|_| bad(format!("frame {frame:?} is not a whole number")))?;
            let action = parts.next().ok_or_else(|| bad("no action".into()))?;
            let args = parts.next().unwrap_or("").trim();
            let words: Vec<&str> = args.split_whitespace().collect();
            let updown = |w: Option<&&str>| match w.copied() {
                Some("down") => Ok(true),
                Some("up") => Ok(false),
                other => Err(bad(format!("expected down or up, got {other:?}"))),
            };
            let num = |w: Option<&&str>, what: &str| -> Result<f64, ScriptError> {
                w.and_then(|s| s.parse::<f64>().ok())
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| bad(format!("{what}: expected a number, got {w:?}")))
            };
            let path = || -> Result<PathBuf, ScriptError> {
                if args.is_empty() {
                    Err(bad(format!("{action}: no path")))
                } else {
                    Ok(PathBuf::from(args))
                }
            };
            let a = match action {
                "key" => {
                    let name = words.first().copied().unwrap_or("");
                    let code = key_code(name)
                        .ok_or_else(|| bad(format!("unknown key {name:?} (winit names: KeyW, ShiftLeft, Home, F1, …)")))?;
                    ScriptAction::Key {
                        code,
                        down: updown(words.get(1))?,
                    }
                }
                "move" => ScriptAction::Move(num(words.first(), "x")?, num(words.get(1), "y")?),
                "button" => {
                    let b = match words.first().copied() {
                        Some("left") => ScriptButton::Left,
                        Some("right") => ScriptButton::Right,
                        Some("middle") => ScriptButton::Middle,
                        other => {
                            return Err(bad(format!(
                                "expected left, right or middle, got {other:?}"
                            )))
                        }
                    };
                    ScriptAction::Button(b, updown(words.get(1))?)
                }
                "wheel" => ScriptAction::Wheel(num(words.first(), "dy")? as f32),
                "drop" => ScriptAction::Drop(path()?),
                "save" => ScriptAction::Save(path()?),
                "screenshot" => ScriptAction::Screenshot(path()?),
                "undo" => ScriptAction::Undo,
                "redo" => ScriptAction::Redo,
                other => {
                    return Err(bad(format!(
                        "unknown action {other:?} (key, move, button, wheel, drop, save, undo, redo, screenshot)"
                    )))
                }
            };
            events.push((frame, a));
        }
        events.sort_by_key(|e| e.0);
        Ok(Self { events })
    }

    /// The last frame an action happens at (`None`: an empty script).
    pub fn last_frame(&self) -> Option<u32> {
        self.events.last().map(|e| e.0)
    }

    /// The actions of frame `frame`, in order.
    pub fn at(&self, frame: u32) -> impl Iterator<Item = &ScriptAction> {
        let start = self.events.partition_point(|e| e.0 < frame);
        self.events[start..]
            .iter()
            .take_while(move |e| e.0 == frame)
            .map(|e| &e.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scripts_parse_and_errors_name_the_line() {
        let s = Script::parse(
            "# a stroke\n10 move 640 360\n10 button left down\n\n30 button left up\n5 key KeyW down\n40 key ShiftLeft up\n41 wheel -2.5\n50 save out/edited.png\n51 undo\n52 redo\n53 drop maps/a b.tif\n60 screenshot shot.png\n",
        )
        .unwrap();
        assert_eq!(s.events.len(), 11);
        assert_eq!(
            s.events[0],
            (
                5,
                ScriptAction::Key {
                    code: KeyCode::KeyW,
                    down: true
                }
            )
        );
        assert_eq!(s.at(10).count(), 2);
        assert_eq!(s.last_frame(), Some(60));
        assert_eq!(
            s.events[9].1,
            ScriptAction::Drop(PathBuf::from("maps/a b.tif"))
        );
        for (text, line) in [
            ("x move 1 2", 1),
            ("1 move 1", 1),
            ("\n2 key KeyWW down", 2),
            ("1 key F13 down", 1),
            ("1 button left sideways", 1),
            ("1 jump", 1),
            ("1 save", 1),
            ("1 wheel nan", 1),
        ] {
            assert_eq!(Script::parse(text).unwrap_err().line, line, "{text}");
        }
        for name in [
            "KeyA",
            "KeyZ",
            "Digit0",
            "F1",
            "F12",
            "Home",
            "ControlLeft",
            "Space",
        ] {
            assert!(key_code(name).is_some(), "{name}");
        }
    }
}
