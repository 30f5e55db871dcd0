//! Reads a spoken or typed answer: its yes/no phrase and any extra description (the paper's
//! Res_p = {yes, yeah, yep, sure} and Res_n = {no, nope}, and the other ways people confirm or deny:
//! "correct", "that's it", "yeah, that one", "not that one", "wrong"); a bare description with no
//! yes or no ("the one on the left"); or "it isn't here". Case, apostrophes and punctuation do not
//! matter. A reply that is none of these is refused with its first word named (the robot asks
//! again; it never guesses).

use invigorate_msg::Response;

pub const POSITIVE: &[&str] = &[
    "yes",
    "yeah",
    "yep",
    "yup",
    "sure",
    "correct",
    "right",
    "exactly",
    "indeed",
    "affirmative",
    "thats it",
    "thats right",
    "thats the one",
    "thats correct",
    "that is it",
    "that is right",
    "that is the one",
    "that one",
    "this one",
    "it is",
    "uh huh",
    "ok",
    "okay",
];
pub const NEGATIVE: &[&str] = &[
    "no",
    "nope",
    "nah",
    "wrong",
    "incorrect",
    "negative",
    "not that one",
    "not this one",
    "not that",
    "not it",
    "thats not it",
    "thats wrong",
    "thats not the one",
    "that is not it",
    "that is wrong",
    "it is not",
    "its not",
    "it isnt",
    "no way",
];
/// Words after the yes/no that only repeat it ("yeah, that one", "no, not that one").
const ECHOES: &[&str] = &[
    "that one",
    "this one",
    "thats it",
    "thats the one",
    "not that one",
    "not this one",
];

/// The words of a reply, lowercased, apostrophes dropped ("that's" -> "thats"), punctuation as spaces.
fn words(text: &str) -> Vec<String> {
    text.to_lowercase()
        .chars()
        .filter(|c| !matches!(c, '\'' | '\u{2019}'))
        .map(|c| if c.is_alphanumeric() { c } else { ' ' })
        .collect::<String>()
        .split_whitespace()
        .map(str::to_string)
        .collect()
}

/// The longest phrase of `phrases` that `w` starts with: how many words it spans.
fn starts_with(w: &[String], phrases: &[&str]) -> usize {
    phrases
        .iter()
        .map(|p| p.split(' ').collect::<Vec<_>>())
        .filter(|p| p.len() <= w.len() && p.iter().zip(w).all(|(a, b)| a == b))
        .map(|p| p.len())
        .max()
        .unwrap_or(0)
}

/// "It isn't here": the person says the object is not on the table (possibly after a "no").
pub const NOT_HERE: &[&str] = &[
    "it isnt here",
    "it is not here",
    "its not here",
    "isnt here",
    "not here",
    "it isnt there",
    "its not there",
    "it is not there",
    "it isnt on the table",
    "its not on the table",
    "it is not on the table",
    "not on the table",
    "there is none",
    "theres none",
    "none of them",
    "none of these",
    "i dont see it",
    "its missing",
    "it is missing",
    "its gone",
    "it is gone",
];

/// What a reply says.
#[derive(Clone, Debug, PartialEq)]
pub enum Reply {
    /// Yes or no to the question, with any description after it ("no, the red one").
    YesNo(Response, Option<String>),
    /// Only a description, no yes or no ("the one on the left"): re-grounded, no answer evidence.
    Describes(String),
    /// The object is not on the table: the episode ends with the robot saying so.
    NotHere,
}

/// A reply that names an object without saying yes or no: words outside the vocabulary are left
/// out, and something must remain (an object, a colour or a place).
fn describes_something(text: &str) -> bool {
    invigorate_language::Expression::parse_lenient(text, &|_| None).is_ok_and(|e| {
        let s = &e.subject;
        s.noun != "object" || !s.colours.is_empty() || s.location.is_some() || e.relation.is_some()
    })
}

pub fn parse_reply(text: &str) -> Result<Reply, String> {
    let w = words(text);
    let Some(first) = w.first() else {
        return Err("empty answer: say yes or no".into());
    };
    // "It isn't here", also after a "no" ("no, it's not here").
    let after_no = usize::from(matches!(first.as_str(), "no" | "nope" | "nah"));
    if starts_with(&w, NOT_HERE) > 0 || starts_with(&w[after_no..], NOT_HERE) > 0 {
        return Ok(Reply::NotHere);
    }
    let (yes, no) = (starts_with(&w, POSITIVE), starts_with(&w, NEGATIVE));
    let (response, mut used) = match (yes, no) {
        (0, 0) if describes_something(&w.join(" ")) => return Ok(Reply::Describes(w.join(" "))),
        (0, 0) => {
            return Err(format!(
                "unknown answer word '{first}': start with yes, yeah, correct, that's it, no, nope, wrong or not that one, \
                 say which object, or say it isn't here"
            ))
        }
        // "no" inside "not that one" is the longer phrase's; "it is" vs "it isnt": the longer wins.
        (y, n) if y > n => (Response::Yes, y),
        (_, n) => (Response::No, n),
    };
    loop {
        let e = starts_with(&w[used..], ECHOES);
        if e == 0 {
            break;
        }
        used += e;
    }
    let extra = w[used..].join(" ");
    Ok(Reply::YesNo(response, (!extra.is_empty()).then_some(extra)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_answer(t: &str) -> Result<(Response, Option<String>), String> {
        match parse_reply(t)? {
            Reply::YesNo(r, extra) => Ok((r, extra)),
            other => Err(format!("{other:?}")),
        }
    }

    #[test]
    fn answers_split_into_phrase_and_description() {
        assert_eq!(parse_answer("Yes"), Ok((Response::Yes, None)));
        assert_eq!(parse_answer(" nope. "), Ok((Response::No, None)));
        assert_eq!(
            parse_answer("No, the one on the left"),
            Ok((Response::No, Some("the one on the left".into())))
        );
        assert!(parse_answer("maybe").unwrap_err().contains("'maybe'"));
        assert!(parse_answer("   ").is_err());
        assert!(parse_answer("?!").is_err());
    }

    #[test]
    fn a_bare_description_and_it_isnt_here() {
        assert_eq!(
            parse_reply("The RED cup, please"),
            Ok(Reply::Describes("the red cup please".into()))
        );
        assert_eq!(
            parse_reply("the one on the left"),
            Ok(Reply::Describes("the one on the left".into()))
        );
        for t in [
            "It isn't here.",
            "it's not here",
            "No, it's not on the table",
            "none of them",
            "Nope, not here!",
            "I don't see it",
        ] {
            assert_eq!(parse_reply(t), Ok(Reply::NotHere), "{t}");
        }
        // Neither: asked again, never guessed.
        for t in ["hmm", "I don't know", "maybe", "what?"] {
            assert!(parse_reply(t).is_err(), "{t}");
        }
        // "It isn't" alone still answers no.
        assert_eq!(parse_answer("it isn't"), Ok((Response::No, None)));
    }

    #[test]
    fn the_common_phrasings_of_yes_and_no() {
        for t in [
            "yes",
            "YEAH, that one",
            "Correct.",
            "That's it!",
            "that’s the one",
            "yep",
            "Sure thing",
            "right",
        ] {
            assert_eq!(parse_answer(t).map(|a| a.0), Ok(Response::Yes), "{t}");
        }
        for t in [
            "no",
            "Not that one",
            "WRONG",
            "nope!",
            "that's not it",
            "No, not that one.",
            "it isn't",
        ] {
            assert_eq!(parse_answer(t).map(|a| a.0), Ok(Response::No), "{t}");
        }
        // Echoes of the yes/no are not a description; what follows them is.
        assert_eq!(parse_answer("yeah, that one"), Ok((Response::Yes, None)));
        assert_eq!(parse_answer("No, not that one."), Ok((Response::No, None)));
        assert_eq!(
            parse_answer("No! The RED cup, please"),
            Ok((Response::No, Some("the red cup please".into())))
        );
        for t in ["hmm", "I don't know"] {
            assert!(parse_reply(t).is_err(), "{t}");
        }
    }
}
