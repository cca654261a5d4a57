//! Fitting one-line texts to a width in display columns: pieces kept whole or left out by
//! priority, free text (names, paths, error reasons) shortened with an ellipsis.

use ratatui::style::Style;
use ratatui::text::{Line, Span};

/// What stands for the cut part of a shortened text (ASCII, so `--ascii` keeps it).
pub const ELLIPSIS: &str = "...";
/// Free text narrower than this (ellipsis included) is left out rather than shown.
const MIN_FREE: usize = 4;

/// Display columns of a text.
pub fn width(s: &str) -> usize {
    Span::raw(s).width()
}

/// `text` in at most `cols` columns: whole if it fits, else cut with [`ELLIPSIS`] at the end.
pub fn shorten(text: &str, cols: usize) -> String {
    if width(text) <= cols {
        return text.to_string();
    }
    let Some(budget) = cols.checked_sub(ELLIPSIS.len()) else {
        return ELLIPSIS[..cols].to_string();
    };
    let mut out = String::new();
    let mut used = 0;
    let mut buf = [0u8; 4];
    for c in text.chars() {
        let w = width(c.encode_utf8(&mut buf));
        if used + w > budget {
            break;
        }
        used += w;
        out.push(c);
    }
    let out = out.trim_end().to_string();
    out + ELLIPSIS
}

/// The root cause of an error chain `context: context: cause`, without an `(os error N)`.
pub fn root_cause(reason: &str) -> &str {
    let cause = reason.rsplit(": ").next().unwrap_or(reason);
    match cause.rfind(" (os error ") {
        Some(i) if cause.ends_with(')') => &cause[..i],
        _ => cause,
    }
}

/// An error reason in at most `cols` columns. What went wrong matters most, so when the whole
/// does not fit the root cause is kept and the context before it is cut:
/// `cannot create /tmp/re...: Not a directory`.
pub fn shorten_reason(reason: &str, cols: usize) -> String {
    if width(reason) <= cols {
        return reason.to_string();
    }
    let cause = root_cause(reason);
    let Some((head, _)) = reason.rsplit_once(": ") else {
        return shorten(reason, cols);
    };
    let tail = format!(": {cause}");
    match cols.checked_sub(width(&tail)) {
        Some(room) if room >= MIN_FREE + 2 => shorten(head, room) + &tail,
        _ => shorten(cause, cols),
    }
}

/// How a piece fits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fit {
    /// Shown whole or not at all.
    Whole,
    /// Free text cut at the end.
    Text,
    /// An error reason ([`shorten_reason`]).
    Reason,
}

/// A piece of a line. Pieces of one group show or go together; groups are fitted in order of
/// `group` (lowest first); free pieces get what room the whole ones leave, in the same order.
/// `pre` and `post` frame a free text and show only with it.
#[derive(Debug, Clone)]
pub struct Piece {
    pub group: u8,
    pub fit: Fit,
    pub pre: &'static str,
    pub text: String,
    pub post: &'static str,
    pub style: Style,
    /// Style of `pre` and `post` (separators are often dimmer than the text).
    pub frame_style: Style,
}

impl Piece {
    pub fn whole(group: u8, text: impl Into<String>, style: Style) -> Piece {
        Piece {
            group,
            fit: Fit::Whole,
            pre: "",
            text: text.into(),
            post: "",
            style,
            frame_style: style,
        }
    }

    pub fn free(
        group: u8,
        fit: Fit,
        pre: &'static str,
        text: impl Into<String>,
        post: &'static str,
        style: Style,
    ) -> Piece {
        Piece {
            group,
            fit,
            pre,
            text: text.into(),
            post,
            style,
            frame_style: style,
        }
    }

    /// `pre` and `post` in their own style.
    pub fn framed(mut self, style: Style) -> Piece {
        self.frame_style = style;
        self
    }
}

/// Lays the pieces out (in their order) in at most `cols` columns.
pub fn fit_line(pieces: Vec<Piece>, cols: usize) -> Line<'static> {
    let mut groups: Vec<u8> = pieces.iter().map(|p| p.group).collect();
    groups.sort_unstable();
    groups.dedup();
    // Whole pieces, a group at a time while they fit.
    let mut shown = vec![false; groups.len()];
    let mut used = 0;
    for (i, g) in groups.iter().enumerate() {
        let w: usize = pieces
            .iter()
            .filter(|p| p.group == *g && p.fit == Fit::Whole)
            .map(|p| width(&p.text))
            .sum();
        if used + w <= cols {
            used += w;
            shown[i] = true;
        }
    }
    let group_shown = |g: u8| shown[groups.binary_search(&g).expect("a group")];
    // Free texts, in group order, in the room left.
    let mut texts: Vec<Option<String>> = vec![None; pieces.len()];
    let mut shorts: Vec<bool> = vec![false; pieces.len()];
    let mut order: Vec<usize> = (0..pieces.len()).collect();
    order.sort_by_key(|&i| pieces[i].group);
    for i in order {
        let p = &pieces[i];
        if !group_shown(p.group) {
            continue;
        }
        if p.fit == Fit::Whole {
            texts[i] = Some(p.text.clone());
            continue;
        }
        if p.text.is_empty() {
            continue;
        }
        let frame = width(p.pre) + width(p.post);
        let room = cols - used;
        let full = frame + width(&p.text);
        let t = if full <= room {
            p.text.clone()
        } else if room >= frame + MIN_FREE {
            match p.fit {
                Fit::Reason => shorten_reason(&p.text, room - frame),
                _ => shorten(&p.text, room - frame),
            }
        } else {
            continue;
        };
        used += frame + width(&t);
        texts[i] = Some(t);
        shorts[i] = true;
    }
    let mut spans = Vec::new();
    for ((p, t), free) in pieces.into_iter().zip(texts).zip(shorts) {
        let Some(t) = t else { continue };
        if free && !p.pre.is_empty() {
            spans.push(Span::styled(p.pre, p.frame_style));
        }
        spans.push(Span::styled(t, p.style));
        if free && !p.post.is_empty() {
            spans.push(Span::styled(p.post, p.frame_style));
        }
    }
    Line::from(spans)
}

/// `text` in lines of at most `cols` columns, broken at spaces where it can be.
pub fn wrap(text: &str, cols: usize) -> Vec<String> {
    let cols = cols.max(1);
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split(' ') {
        let mut word = word.to_string();
        loop {
            let sep = usize::from(!line.is_empty());
            if width(&line) + sep + width(&word) <= cols {
                if sep == 1 {
                    line.push(' ');
                }
                line.push_str(&word);
                break;
            }
            if !line.is_empty() {
                lines.push(std::mem::take(&mut line));
                continue;
            }
            // A word longer than a line: cut it.
            let mut head = String::new();
            let mut buf = [0u8; 4];
            let mut rest = word.chars().peekable();
            while let Some(&c) = rest.peek() {
                if width(&head) + width(c.encode_utf8(&mut buf)) > cols && !head.is_empty() {
                    break;
                }
                head.push(c);
                rest.next();
            }
            lines.push(head);
            word = rest.collect();
            if word.is_empty() {
                break;
            }
        }
    }
    if !line.is_empty() || lines.is_empty() {
        lines.push(line);
    }
    lines
}

/// A number with `n` significant digits (exponent form outside 1e-4..1e7).
pub fn sig(v: f64, n: usize) -> String {
    let a = v.abs();
    if !v.is_finite() {
        return "--".into();
    }
    if a == 0.0 {
        return "0".into();
    }
    if !(1e-4..1e7).contains(&a) {
        return format!("{v:.*e}", n.saturating_sub(1));
    }
    let d = (n as i32 - 1 - a.log10().floor() as i32).max(0) as usize;
    format!("{v:.d$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text(l: &Line) -> String {
        l.spans.iter().map(|s| s.content.as_ref()).collect()
    }

    #[test]
    fn shorten_counts_display_columns() {
        assert_eq!(shorten("abcdef", 6), "abcdef");
        assert_eq!(shorten("abcdef", 5), "ab...");
        assert_eq!(shorten("ab cdef", 6), "ab...");
        assert_eq!(shorten("abcdef", 2), "..");
        // Wide characters take two columns each.
        assert_eq!(shorten("日本語テキスト", 9), "日本語...");
        assert!(width(&shorten("日本語テキスト", 8)) <= 8);
    }

    #[test]
    fn a_reason_keeps_its_root_cause() {
        let r = "cannot create /tmp/review/notadir/logs: Not a directory (os error 20)";
        assert_eq!(root_cause(r), "Not a directory");
        assert_eq!(shorten_reason(r, 100), r);
        let s = shorten_reason(r, 40);
        assert_eq!(s, "cannot create /tmp/r...: Not a directory");
        assert!(width(&s) <= 40);
        assert_eq!(shorten_reason(r, 12), "Not a dir...");
    }

    #[test]
    fn pieces_go_by_group_and_free_text_takes_what_is_left() {
        let st = Style::default();
        let pieces = || {
            vec![
                Piece::whole(0, "AAAA", st),
                Piece::free(2, Fit::Text, " (", "free text here", ")", st),
                Piece::whole(1, " BBBB", st),
            ]
        };
        assert_eq!(text(&fit_line(pieces(), 80)), "AAAA (free text here) BBBB");
        assert_eq!(text(&fit_line(pieces(), 20)), "AAAA (free...) BBBB");
        assert_eq!(text(&fit_line(pieces(), 12)), "AAAA BBBB");
        assert_eq!(text(&fit_line(pieces(), 6)), "AAAA");
    }

    #[test]
    fn wrap_breaks_at_spaces_and_cuts_long_words() {
        assert_eq!(wrap("ab cd ef", 5), vec!["ab cd", "ef"]);
        assert_eq!(wrap("abcdefgh", 3), vec!["abc", "def", "gh"]);
        assert_eq!(wrap("", 3), vec![""]);
    }
}
