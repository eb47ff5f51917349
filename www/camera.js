// camera.js: frame sources for the demo: the webcam (getUserMedia), a video file, the bundled sample
// clip (a video at a URL) and an image file.
//
// Every opener resolves to a Source with one small interface, so main.js never asks which kind it has:
//
//   source.label                 what to show the user ("webcam", the file name)
//   source.width, source.height  frame size in px
//   source.hasNewFrame()         true when a frame not grabbed yet is available
//   await source.grab()          an ImageBitmap of the current frame; the caller owns it (transfer or close it)
//   source.frameTimeMs           the grabbed frame's time, ms, monotonic within the source (the tracker's
//                                timestamps): performance.now() for the webcam and still images, the video's
//                                currentTime for files and the sample clip, counting on across loops
//   source.close()               stops the camera tracks, releases the file
//
// Failures (no camera, permission denied, a file the browser cannot decode) reject with an Error whose
// message says what was being opened.

/** Camera resolution we ask for; the camera may deliver another one, frames carry their own size. */
const WEBCAM_IDEAL_SIZE = { width: 640, height: 480 };

/** HTMLMediaElement.HAVE_CURRENT_DATA: the element has a frame that can be drawn. */
const HAVE_CURRENT_DATA = 2;

/** Opens the default camera. */
export async function openWebcam() {
  if (!navigator.mediaDevices?.getUserMedia) {
    throw new Error('this browser has no camera API (navigator.mediaDevices.getUserMedia); the page must be served from localhost or https');
  }
  let stream;
  try {
    stream = await navigator.mediaDevices.getUserMedia({
      audio: false,
      video: { width: { ideal: WEBCAM_IDEAL_SIZE.width }, height: { ideal: WEBCAM_IDEAL_SIZE.height } },
    });
  } catch (error) {
    throw new Error(`could not open the webcam: ${error.name}: ${error.message}`);
  }
  const video = newVideoElement();
  video.srcObject = stream;
  return startVideo(video, 'webcam', { live: true }, () => {
    for (const track of stream.getTracks()) track.stop();
    video.srcObject = null;
  });
}

/** Plays a video file (a File from an <input type=file>) in a loop. */
export async function openVideoFile(file) {
  const url = URL.createObjectURL(file);
  const video = newVideoElement();
  video.loop = true;
  video.src = url;
  try {
    return await startVideo(video, file.name, { live: false }, () => {
      video.removeAttribute('src');
      video.load();
      URL.revokeObjectURL(url);
    });
  } catch (error) {
    URL.revokeObjectURL(url);
    throw new Error(`could not play the video file ${file.name}: ${error.message}`);
  }
}

/** Plays the video at `url` (the bundled sample clip) in a loop. */
export async function openVideoUrl(url, label) {
  const video = newVideoElement();
  video.loop = true;
  video.src = url;
  try {
    return await startVideo(video, label, { live: false }, () => {
      video.removeAttribute('src');
      video.load();
    });
  } catch (error) {
    throw new Error(`could not play ${label} (${url}): ${error.message}; bash scripts/make-sample.sh makes it`);
  }
}

/**
 * Decodes an image file (a File or Blob) once; its single frame is "new" until grabbed, or, with
 * `repeat`, always (the image is processed over and over, as a still video: for timing).
 */
export async function openImageFile(file, { repeat = false } = {}) {
  let bitmap;
  try {
    bitmap = await createImageBitmap(file);
  } catch (error) {
    throw new Error(`could not decode the image file ${file.name ?? ''}: ${error.message}`);
  }
  return new ImageSource(bitmap, file.name ?? 'image', repeat);
}

/** A muted, inline video element. It is never attached to the page: the renderer draws its frames. */
function newVideoElement() {
  const video = document.createElement('video');
  video.muted = true;
  video.playsInline = true;
  return video;
}

async function startVideo(video, label, { live }, cleanup) {
  const failed = new Promise((_, reject) => {
    video.addEventListener('error', () => reject(new Error(video.error?.message || 'the media could not be decoded')), { once: true });
  });
  try {
    await Promise.race([video.play(), failed]);
    if (video.readyState < HAVE_CURRENT_DATA) {
      await Promise.race([new Promise((resolve) => video.addEventListener('loadeddata', resolve, { once: true })), failed]);
    }
  } catch (error) {
    cleanup();
    throw error;
  }
  return new VideoSource(video, label, live, cleanup);
}

/** A playing <video> (camera stream or file). */
class VideoSource {
  constructor(video, label, live, cleanup) {
    this.video = video;
    this.label = label;
    this.live = live;
    this.cleanup = cleanup;
    this.grabbedKey = undefined;
    this.frameTimeMs = 0;
    // A looping file's currentTime jumps back at the end; each loop adds what came before.
    this.loopOffsetMs = 0;
    this.lastMediaMs = 0;
    // requestVideoFrameCallback counts the frames actually presented, so a slow camera is never
    // processed twice per frame; currentTime is the fallback where it is missing.
    this.presentedFrames = 0;
    this.closed = false;
    if ('requestVideoFrameCallback' in video) {
      const onFrame = (_now, metadata) => {
        this.presentedFrames = metadata.presentedFrames;
        if (!this.closed) video.requestVideoFrameCallback(onFrame);
      };
      video.requestVideoFrameCallback(onFrame);
      this.frameKey = () => this.presentedFrames;
    } else {
      this.frameKey = () => video.currentTime;
    }
  }

  get width() {
    return this.video.videoWidth;
  }

  get height() {
    return this.video.videoHeight;
  }

  hasNewFrame() {
    return !this.closed && this.video.readyState >= HAVE_CURRENT_DATA && this.frameKey() !== this.grabbedKey;
  }

  async grab() {
    this.grabbedKey = this.frameKey();
    this.frameTimeMs = this.live ? performance.now() : this.#mediaTimeMs();
    return createImageBitmap(this.video);
  }

  /** currentTime in ms, counting on across loops. */
  #mediaTimeMs() {
    const t = this.video.currentTime * 1000;
    if (t < this.lastMediaMs) {
      const duration = this.video.duration * 1000;
      this.loopOffsetMs += Number.isFinite(duration) && duration >= this.lastMediaMs ? duration : this.lastMediaMs;
    }
    this.lastMediaMs = t;
    return this.loopOffsetMs + t;
  }

  close() {
    this.closed = true;
    this.video.pause();
    this.cleanup();
  }
}

/** A decoded still image. */
class ImageSource {
  constructor(bitmap, label, repeat) {
    this.bitmap = bitmap;
    this.label = label;
    this.repeat = repeat;
    this.grabbed = false;
    this.frameTimeMs = 0;
  }

  get width() {
    return this.bitmap.width;
  }

  get height() {
    return this.bitmap.height;
  }

  hasNewFrame() {
    return (this.repeat || !this.grabbed) && this.bitmap !== null;
  }

  /** A copy of the image (the original stays here, so it can be processed again after a parameter change). */
  async grab() {
    this.grabbed = true;
    this.frameTimeMs = performance.now();
    return createImageBitmap(this.bitmap);
  }

  close() {
    this.bitmap?.close();
    this.bitmap = null;
  }
}
