// params.js: the detector parameters the user can change while the demo runs.
//
// Each field is one option of `PoseDetector.fromBytes(model, options)`:
//   min height (px)  minHeightPx     the smallest person sought
//   stride (px)      stridePx        window stride
//   nc               cascades        cascades per window
//   nf               filterCascades  cascades tried first (adaptive filtering)
//   threshold        minScore        the least score of a person
//   seed             seed            cascades drawn on line from this seed (empty: the stored ensemble)
// Initial values come from the form's defaults, overridden by URL parameters of the same names as
// the options (`?minHeightPx=64&cascades=50`); every change in the form is reported to the
// listener, which re-creates the detector in the worker (the frame on screen is detected again).
//
// Values are deliberately not range-checked here: PoseDetector validates its options and throws a
// message naming the bad value, and that message is what the user sees (#error). The limits live in
// one place, the Rust code.

/** Option name -> the form field's id. */
const FIELDS = {
  minHeightPx: 'min-height',
  stridePx: 'stride',
  cascades: 'cascades',
  filterCascades: 'filter-cascades',
  minScore: 'min-score',
  seed: 'seed',
};

export class Params {
  /**
   * @param {HTMLFormElement} form holds a number input per option (ids in FIELDS)
   * @param {URLSearchParams} search the page's URL parameters
   */
  constructor(form, search) {
    this.inputs = Object.fromEntries(Object.entries(FIELDS).map(([key, id]) => [key, form.querySelector(`#${id}`)]));
    this.values = {};
    for (const [key, input] of Object.entries(this.inputs)) {
      this.values[key] = numberOrUndefined(search.has(key) ? search.get(key) : input.value);
      input.value = this.values[key] === undefined ? '' : String(this.values[key]);
    }
    this.listeners = [];
    form.addEventListener('submit', (event) => event.preventDefault());
    for (const [key, input] of Object.entries(this.inputs)) {
      input.addEventListener('change', () => {
        this.values[key] = numberOrUndefined(input.value);
        for (const listener of this.listeners) listener(this.options);
      });
    }
  }

  /** The options for `PoseDetector.fromBytes`; an empty field is left out (the library's default). */
  get options() {
    const options = {};
    for (const [key, value] of Object.entries(this.values)) if (value !== undefined) options[key] = value;
    return options;
  }

  /** Calls `listener(options)` after every change the user makes. */
  onChange(listener) {
    this.listeners.push(listener);
  }
}

/** A field's text as a number; '' (empty, or text the browser could not parse) as undefined. */
function numberOrUndefined(text) {
  return text.trim() === '' ? undefined : Number(text);
}
