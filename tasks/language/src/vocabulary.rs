//! The words the robot understands: object nouns (with the COCO classes a detector may call them),
//! colours, places on the table, relations, and the words that carry nothing.

/// An object noun: its canonical name and the COCO class names the detector uses for it (empty for
/// objects no COCO class covers, such as boxes and toys).
pub struct Noun {
    pub words: &'static [&'static str],
    pub name: &'static str,
    pub coco: &'static [&'static str],
}

pub const NOUNS: &[Noun] = &[
    Noun {
        words: &["cup", "cups", "mug", "mugs"],
        name: "cup",
        coco: &["cup"],
    },
    Noun {
        words: &["glass", "glasses"],
        name: "glass",
        coco: &["wine glass", "cup"],
    },
    Noun {
        words: &["bottle", "bottles"],
        name: "bottle",
        coco: &["bottle"],
    },
    Noun {
        words: &["banana", "bananas"],
        name: "banana",
        coco: &["banana"],
    },
    Noun {
        words: &["apple", "apples"],
        name: "apple",
        coco: &["apple"],
    },
    Noun {
        words: &["orange", "oranges"],
        name: "orange",
        coco: &["orange"],
    },
    Noun {
        words: &["knife", "knives"],
        name: "knife",
        coco: &["knife"],
    },
    Noun {
        words: &["fork", "forks"],
        name: "fork",
        coco: &["fork"],
    },
    Noun {
        words: &["spoon", "spoons"],
        name: "spoon",
        coco: &["spoon"],
    },
    Noun {
        words: &["bowl", "bowls"],
        name: "bowl",
        coco: &["bowl"],
    },
    Noun {
        words: &["remote", "remotes", "controller"],
        name: "remote",
        coco: &["remote"],
    },
    Noun {
        words: &["mouse", "mice"],
        name: "mouse",
        coco: &["mouse"],
    },
    Noun {
        words: &["keyboard"],
        name: "keyboard",
        coco: &["keyboard"],
    },
    Noun {
        words: &["phone", "cellphone", "smartphone"],
        name: "phone",
        coco: &["cell phone"],
    },
    Noun {
        words: &["toothbrush", "toothbrushes"],
        name: "toothbrush",
        coco: &["toothbrush"],
    },
    Noun {
        words: &["book", "books", "notebook", "notebooks"],
        name: "notebook",
        coco: &["book"],
    },
    Noun {
        words: &["ball", "balls"],
        name: "ball",
        coco: &["sports ball"],
    },
    Noun {
        words: &["scissors"],
        name: "scissors",
        coco: &["scissors"],
    },
    Noun {
        words: &["vase"],
        name: "vase",
        coco: &["vase"],
    },
    Noun {
        words: &["clock"],
        name: "clock",
        coco: &["clock"],
    },
    Noun {
        words: &["laptop"],
        name: "laptop",
        coco: &["laptop"],
    },
    Noun {
        words: &["carrot", "carrots"],
        name: "carrot",
        coco: &["carrot"],
    },
    Noun {
        words: &["teddy", "bear"],
        name: "teddy bear",
        coco: &["teddy bear"],
    },
    Noun {
        words: &["box", "boxes", "carton", "package"],
        name: "box",
        coco: &[],
    },
    Noun {
        words: &["toy", "toys"],
        name: "toy",
        coco: &[],
    },
    Noun {
        words: &["can", "cans", "tin"],
        name: "can",
        coco: &[],
    },
    Noun {
        words: &["screwdriver"],
        name: "screwdriver",
        coco: &[],
    },
    Noun {
        words: &["gripper"],
        name: "gripper",
        coco: &[],
    },
    Noun {
        words: &["turner", "spatula"],
        name: "turner",
        coco: &[],
    },
    Noun {
        words: &["tape"],
        name: "tape",
        coco: &[],
    },
    Noun {
        words: &["marker", "pen", "pens"],
        name: "pen",
        coco: &[],
    },
    Noun {
        words: &["cap", "lid"],
        name: "cap",
        coco: &[],
    },
    Noun {
        words: &["object", "thing", "item"],
        name: "object",
        coco: &[],
    },
];

/// Colour words and the colour name (as the detector's colour attributes use it) each means.
pub const COLOURS: &[(&str, &str)] = &[
    ("black", "black"),
    ("white", "white"),
    ("grey", "grey"),
    ("gray", "grey"),
    ("silver", "grey"),
    ("red", "red"),
    ("orange", "orange"),
    ("yellow", "yellow"),
    ("green", "green"),
    ("blue", "blue"),
    ("purple", "purple"),
    ("violet", "purple"),
    ("pink", "pink"),
    ("brown", "brown"),
];

/// Words that carry nothing for grounding (requests, articles, sizes the robot does not measure).
pub const FILLERS: &[&str] = &[
    "the", "a", "an", "me", "pass", "give", "hand", "get", "grab", "fetch", "bring", "please",
    "pick", "up", "i", "want", "need", "would", "like", "could", "you", "that", "this", "one",
    "to", "of", "is", "it", "which", "small", "big", "large", "little", "tall", "short", "long",
    "side", "some", "my", "there", "and", "id", "im", "in", "at", "over", "here", "thanks",
    "thank",
];

/// The COCO classes the vocabulary names its kinds by, books left out: COCO detectors call boxes
/// books, so a book score says little about whether a box is some other known object.
pub fn coco_kinds_not_books() -> impl Iterator<Item = &'static str> {
    NOUNS
        .iter()
        .flat_map(|n| n.coco.iter().copied())
        .filter(|k| *k != "book")
}

pub fn noun(word: &str) -> Option<&'static Noun> {
    NOUNS.iter().find(|n| n.words.contains(&word))
}

pub fn colour(word: &str) -> Option<&'static str> {
    COLOURS.iter().find(|c| c.0 == word).map(|c| c.1)
}
