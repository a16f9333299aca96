// omnipolar_gv_test_camera: the project's own GigE Vision camera for tests, built on Aravis'
// ArvGvFakeCamera (real GVCP / GVSP on a UDP socket) with a fill callback that streams the
// deterministic TestPattern (by default sim renders of the paper's hyperbolic camera in the sim
// room), so that a client can check every pixel it receives.
//
//   omnipolar_gv_test_camera [--interface 127.0.0.1] [--serial OMNI01] [--sensor 1024x1024]
//                            [--formats Mono8,Mono16,...] [--increment N] [--lost-ratio R]
//                            [--pattern sim|checker]
//
// --formats     the PixelFormat entries the camera offers (default: all of the fake camera's)
// --increment   Width, Height, OffsetX and OffsetY increment, and the minimum width / height
// --lost-ratio  fraction of GVSP packets the camera does not send (0..1); it never resends them
// --pattern     sim: capture/sim renders (default); checker: the polar checkerboard stand-in
//
// Prints "ready <serial> <interface>" on stdout once it answers on GVCP, and runs until SIGINT
// or SIGTERM. The GenICam description is the fake camera's own with the entries above edited,
// written to a temporary file that is removed as soon as the camera has read it.
#include <arv.h>
#include <signal.h>
#include <stdlib.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <string>

#include "capture/aravis/testing/test_pattern.h"

namespace {

using omnipolar::capture::PixelFormat;
using omnipolar::capture::testing::PatternSource;
using omnipolar::capture::testing::TestPattern;

volatile sig_atomic_t g_stop = 0;

struct Options {
  std::string interface_address = "127.0.0.1";
  std::string serial = "OMNI01";
  int sensor_width = 1024;
  int sensor_height = 1024;
  std::set<std::string> formats;  // empty: keep all
  int increment = 1;
  double lost_ratio = 0.0;
  PatternSource pattern = PatternSource::kSimRoom;
};

[[noreturn]] void Usage(const char* why) {
  std::fprintf(stderr,
               "omnipolar_gv_test_camera: %s\nusage: omnipolar_gv_test_camera [--interface ADDR] "
               "[--serial S] [--sensor WxH] [--formats A,B] [--increment N] [--lost-ratio R] "
               "[--pattern sim|checker]\n",
               why);
  std::exit(2);
}

Options Parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) Usage(("missing value after " + arg).c_str());
      return argv[++i];
    };
    if (arg == "--interface") {
      o.interface_address = value();
    } else if (arg == "--serial") {
      o.serial = value();
    } else if (arg == "--sensor") {
      if (std::sscanf(value().c_str(), "%dx%d", &o.sensor_width, &o.sensor_height) != 2 ||
          o.sensor_width < 16 || o.sensor_height < 16 || o.sensor_width > 4096 ||
          o.sensor_height > 4096) {
        Usage("--sensor wants WxH, each in [16, 4096]");
      }
    } else if (arg == "--formats") {
      std::stringstream list(value());
      for (std::string name; std::getline(list, name, ',');) o.formats.insert(name);
    } else if (arg == "--increment") {
      o.increment = std::atoi(value().c_str());
      if (o.increment < 1 || o.increment > 64) Usage("--increment wants 1..64");
    } else if (arg == "--lost-ratio") {
      o.lost_ratio = std::atof(value().c_str());
      if (!(o.lost_ratio >= 0.0 && o.lost_ratio <= 1.0)) Usage("--lost-ratio wants 0..1");
    } else if (arg == "--pattern") {
      const std::string p = value();
      if (p == "sim") {
        o.pattern = PatternSource::kSimRoom;
      } else if (p == "checker") {
        o.pattern = PatternSource::kPolarChecker;
      } else {
        Usage("--pattern wants sim or checker");
      }
    } else if (arg == "--help" || arg == "-h") {
      Usage("help");
    } else {
      Usage(("unknown argument " + arg).c_str());
    }
  }
  return o;
}

// Replaces `from` by `to` inside the first <Tag Name="name"> ... </Tag> element.
void EditElement(std::string* xml, const std::string& tag, const std::string& name,
                 const std::string& from, const std::string& to) {
  const std::size_t start = xml->find("<" + tag + " Name=\"" + name + "\"");
  if (start == std::string::npos) return;
  const std::size_t end = xml->find("</" + tag + ">", start);
  const std::size_t at = xml->find(from, start);
  if (at == std::string::npos || at > end) return;
  xml->replace(at, from.size(), to);
}

// Drops the PixelFormat enumeration entries not in `keep`.
void KeepFormats(std::string* xml, const std::set<std::string>& keep) {
  const std::size_t start = xml->find("<Enumeration Name=\"PixelFormat\"");
  if (start == std::string::npos) return;
  std::size_t pos = start;
  while (true) {
    const std::size_t end_enum = xml->find("</Enumeration>", start);
    const std::size_t entry = xml->find("<EnumEntry Name=\"", pos);
    if (entry == std::string::npos || entry > end_enum) break;
    const std::size_t name_begin = entry + std::strlen("<EnumEntry Name=\"");
    const std::string name = xml->substr(name_begin, xml->find('"', name_begin) - name_begin);
    const std::size_t entry_end = xml->find("</EnumEntry>", entry) + std::strlen("</EnumEntry>");
    if (keep.count(name) == 0) {
      xml->erase(entry, entry_end - entry);
      pos = entry;
    } else {
      pos = entry_end;
    }
  }
}

std::string GenicamXml(const Options& o) {
  ArvFakeCamera* reference = arv_fake_camera_new("reference");
  size_t size = 0;
  const char* data = arv_fake_camera_get_genicam_xml(reference, &size);
  std::string xml(data, size);
  g_object_unref(reference);
  if (!o.formats.empty()) KeepFormats(&xml, o.formats);
  if (o.increment > 1) {
    const std::string inc = "<Inc>" + std::to_string(o.increment) + "</Inc>";
    const std::string min = "<Min>" + std::to_string(o.increment) + "</Min>";
    for (const char* name : {"Width", "Height", "OffsetX", "OffsetY"}) {
      EditElement(&xml, "Integer", name, "<Inc>1</Inc>", inc);
    }
    EditElement(&xml, "Integer", "Width", "<Min>1</Min>", min);
    EditElement(&xml, "Integer", "Height", "<Min>1</Min>", min);
  }
  return xml;
}

struct FillContext {
  ArvFakeCamera* camera = nullptr;
  std::unique_ptr<TestPattern> pattern;
};

std::optional<PixelFormat> OurFormat(ArvPixelFormat f) {
  switch (f) {
    case ARV_PIXEL_FORMAT_MONO_8:
      return PixelFormat::kMono8;
    case ARV_PIXEL_FORMAT_MONO_16:
      return PixelFormat::kMono16;
    case ARV_PIXEL_FORMAT_RGB_8_PACKED:
      return PixelFormat::kRGB8;
    case ARV_PIXEL_FORMAT_BAYER_RG_8:
      return PixelFormat::kBayerRG8;
    default:
      return std::nullopt;
  }
}

// Runs on the fake camera's thread for every frame it sends. The buffer was allocated for the
// camera's payload (width * height * bpp); arv_buffer_get_data's size is not set here.
void Fill(ArvBuffer* buffer, void* data, guint32 /*exposure_us*/, guint32 /*gain*/,
          ArvPixelFormat pixel_format) {
  auto* context = static_cast<FillContext*>(data);
  const int width = arv_buffer_get_image_width(buffer);
  const int height = arv_buffer_get_image_height(buffer);
  guint32 x = 0, y = 0;
  arv_fake_camera_read_register(context->camera, ARV_FAKE_CAMERA_REGISTER_X_OFFSET, &x);
  arv_fake_camera_read_register(context->camera, ARV_FAKE_CAMERA_REGISTER_Y_OFFSET, &y);
  auto* pixels =
      static_cast<std::uint8_t*>(const_cast<void*>(arv_buffer_get_data(buffer, nullptr)));
  if (pixels == nullptr || width <= 0 || height <= 0) return;
  // Formats omnipolar does not deliver (BayerBG8, ...) get the Mono8 image: same byte count.
  const PixelFormat format = OurFormat(pixel_format).value_or(PixelFormat::kMono8);
  context->pattern->Render(arv_buffer_get_frame_id(buffer), static_cast<int>(x),
                           static_cast<int>(y), width, height, format, pixels);
}

}  // namespace

int main(int argc, char** argv) {
  const Options options = Parse(argc, argv);
  struct sigaction action {};
  action.sa_handler = [](int) { g_stop = 1; };
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);

  char xml_path[] = "/tmp/omnipolar-gv-test-camera-XXXXXX.xml";
  const int fd = mkstemps(xml_path, 4);
  if (fd < 0) {
    std::perror("omnipolar_gv_test_camera: mkstemps");
    return 1;
  }
  const std::string xml = GenicamXml(options);
  const bool written = write(fd, xml.data(), xml.size()) == static_cast<ssize_t>(xml.size());
  close(fd);
  if (!written) {
    unlink(xml_path);
    std::fprintf(stderr, "omnipolar_gv_test_camera: cannot write %s\n", xml_path);
    return 1;
  }

  ArvGvFakeCamera* gv_camera = arv_gv_fake_camera_new_full(options.interface_address.c_str(),
                                                           options.serial.c_str(), xml_path);
  if (gv_camera == nullptr || !arv_gv_fake_camera_is_running(gv_camera)) {
    std::fprintf(stderr, "omnipolar_gv_test_camera: cannot serve on %s (address in use?)\n",
                 options.interface_address.c_str());
    if (gv_camera != nullptr) g_object_unref(gv_camera);
    unlink(xml_path);
    return 1;
  }
  // The camera has read its description: the file can go now, so that a SIGKILL leaves nothing.
  unlink(xml_path);
  g_object_set(gv_camera, "gvsp-lost-ratio", options.lost_ratio, nullptr);

  FillContext context;
  context.camera = arv_gv_fake_camera_get_fake_camera(gv_camera);
  context.pattern =
      std::make_unique<TestPattern>(options.pattern, options.sensor_width, options.sensor_height);
  ArvFakeCamera* camera = context.camera;
  arv_fake_camera_write_register(camera, ARV_FAKE_CAMERA_REGISTER_SENSOR_WIDTH,
                                 static_cast<guint32>(options.sensor_width));
  arv_fake_camera_write_register(camera, ARV_FAKE_CAMERA_REGISTER_SENSOR_HEIGHT,
                                 static_cast<guint32>(options.sensor_height));
  arv_fake_camera_write_register(camera, ARV_FAKE_CAMERA_REGISTER_WIDTH,
                                 static_cast<guint32>(options.sensor_width));
  arv_fake_camera_write_register(camera, ARV_FAKE_CAMERA_REGISTER_HEIGHT,
                                 static_cast<guint32>(options.sensor_height));
  arv_fake_camera_set_fill_pattern(camera, Fill, &context);

  std::printf("ready %s %s\n", options.serial.c_str(), options.interface_address.c_str());
  std::fflush(stdout);
  while (!g_stop) usleep(20'000);

  arv_fake_camera_set_fill_pattern(camera, nullptr, nullptr);
  g_object_unref(gv_camera);
  return 0;
}
