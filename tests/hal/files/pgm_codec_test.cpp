#include "hal/files/pgm_codec.h"

#include <gtest/gtest.h>

#include <random>
#include <string>

namespace deltamap::hal {
namespace {

std::string p5(int w, int h, const std::string& data, const std::string& maxval = "255") {
  return "P5\n# a comment\n" + std::to_string(w) + " " + std::to_string(h) + "\n" + maxval + "\n" +
         data;
}

TEST(PgmCodecTest, DecodesBinaryWithComments) {
  const std::string bytes =
      "P5 # c1\n#c2\n3   # width\n2\n# max\n255\n" + std::string("\x00\x10\x20\x30\x40\xff", 6);
  core::Result<RasterImage> image = decodePgm(bytes, 100);
  ASSERT_TRUE(image.isOk()) << image.status().toString();
  EXPECT_EQ(image->width, 3);
  EXPECT_EQ(image->height, 2);
  EXPECT_EQ(image->channels, 1);
  ASSERT_EQ(image->pixels.size(), 6u);
  EXPECT_EQ(image->pixels[0], 0x00);
  EXPECT_EQ(image->pixels[3], 0x30);
  EXPECT_EQ(image->pixels[5], 0xff);
}

TEST(PgmCodecTest, DataMayStartWithWhitespaceByte) {
  // The single separator after maxval is consumed; a following '\n' is pixel data (value 10).
  const std::string bytes = "P5\n2 1\n255\n\n\x07";
  core::Result<RasterImage> image = decodePgm(bytes, 100);
  ASSERT_TRUE(image.isOk()) << image.status().toString();
  EXPECT_EQ(image->pixels[0], 10);
  EXPECT_EQ(image->pixels[1], 7);
}

TEST(PgmCodecTest, DecodesAsciiAndRescalesMaxval) {
  const std::string bytes = "P2\n# ascii\n2 2\n15\n0 15\n# mid comment\n 7\n8\n";
  core::Result<RasterImage> image = decodePgm(bytes, 100);
  ASSERT_TRUE(image.isOk()) << image.status().toString();
  ASSERT_EQ(image->pixels.size(), 4u);
  EXPECT_EQ(image->pixels[0], 0);
  EXPECT_EQ(image->pixels[1], 255);
  EXPECT_EQ(image->pixels[2], (7 * 255 + 7) / 15);  // 119
  EXPECT_EQ(image->pixels[3], (8 * 255 + 7) / 15);  // 136
}

TEST(PgmCodecTest, RefusesWrongMagic) {
  for (const std::string& bytes : {std::string("P6\n1 1\n255\nabc"), std::string("BM......"),
                                   std::string("P"), std::string("P5x 1 1 255\n0")}) {
    core::Result<RasterImage> image = decodePgm(bytes, 100);
    ASSERT_FALSE(image.isOk());
    EXPECT_EQ(image.status().message().find('\n'), std::string::npos);
  }
  core::Result<RasterImage> image = decodePgm("P6\n1 1\n255\nabc", 100);
  EXPECT_NE(image.status().message().find("magic 'P6'"), std::string::npos)
      << image.status().message();
}

TEST(PgmCodecTest, RefusesByteCountDisagreeingWithHeader) {
  core::Result<RasterImage> short_data = decodePgm(p5(3, 2, "abcde"), 100);
  ASSERT_FALSE(short_data.isOk());
  EXPECT_EQ(short_data.status().code(), core::StatusCode::kDataLoss);
  EXPECT_NE(short_data.status().message().find("3x2"), std::string::npos);
  core::Result<RasterImage> long_data = decodePgm(p5(3, 2, "abcdefg"), 100);
  ASSERT_FALSE(long_data.isOk());
  EXPECT_EQ(long_data.status().code(), core::StatusCode::kDataLoss);
  EXPECT_TRUE(decodePgm(p5(3, 2, "abcdef"), 100).isOk());
}

TEST(PgmCodecTest, RefusesBadAsciiData) {
  EXPECT_FALSE(decodePgm("P2 2 2 255 1 2 3", 100).isOk());      // too few
  EXPECT_FALSE(decodePgm("P2 2 2 255 1 2 3 4 5", 100).isOk());  // too many
  EXPECT_FALSE(decodePgm("P2 2 2 255 1 2 x 4", 100).isOk());    // not a number
  EXPECT_FALSE(decodePgm("P2 2 2 255 1 2 3 4a", 100).isOk());
  EXPECT_FALSE(decodePgm("P2 2 2 100 1 2 3 101", 100).isOk());  // above maxval
  EXPECT_TRUE(decodePgm("P2 2 2 255 1 2 3 4", 100).isOk());
}

TEST(PgmCodecTest, RefusesBadHeaders) {
  EXPECT_FALSE(decodePgm(p5(0, 2, ""), 100).isOk());
  EXPECT_FALSE(decodePgm("P5\n2 2\n65535\n12345678", 100).isOk());  // 16-bit
  EXPECT_FALSE(decodePgm("P5\n2 2\n0\n1234", 100).isOk());
  EXPECT_FALSE(decodePgm("P5\n2 -2\n255\n1234", 100).isOk());
  EXPECT_FALSE(decodePgm("P5\n2", 100).isOk());
  EXPECT_FALSE(decodePgm("P5\n2 2\n255", 100).isOk());
  EXPECT_FALSE(decodePgm("P5\n12345678901 2\n255\n", 100).isOk());
  EXPECT_FALSE(decodePgm(p5(2, 2, "\x01\x02\x03\xff", "100"), 100).isOk());  // above maxval
}

TEST(PgmCodecTest, RefusesImagesOverTheLimitBeforeAllocating) {
  // The header claims 100000 x 100000 pixels; only the header is present.
  core::Result<RasterImage> image = decodePgm("P5\n100000 100000\n255\n", 1000);
  ASSERT_FALSE(image.isOk());
  EXPECT_EQ(image.status().code(), core::StatusCode::kOutOfRange);
  EXPECT_FALSE(decodePgm(p5(4, 4, std::string(16, 'a')), 15).isOk());
  EXPECT_TRUE(decodePgm(p5(4, 4, std::string(16, 'a')), 16).isOk());
}

TEST(PgmCodecTest, EncodeDecodeRoundTrip) {
  RasterImage image;
  image.width = 17;
  image.height = 5;
  for (int i = 0; i < 17 * 5; ++i) image.pixels.push_back(static_cast<std::uint8_t>(i * 3));
  core::Result<std::string> bytes = encodePgm(image);
  ASSERT_TRUE(bytes.isOk());
  EXPECT_EQ(bytes->substr(0, 3), "P5\n");
  core::Result<RasterImage> back = decodePgm(*bytes, 1000);
  ASSERT_TRUE(back.isOk()) << back.status().toString();
  EXPECT_EQ(back->width, 17);
  EXPECT_EQ(back->height, 5);
  EXPECT_EQ(back->pixels, image.pixels);
  image.channels = 2;
  EXPECT_FALSE(encodePgm(image).isOk());
}

TEST(PgmCodecTest, MutatedFilesNeverCrashAndDecodeConsistently) {
  RasterImage image;
  image.width = 9;
  image.height = 7;
  for (int i = 0; i < 63; ++i) image.pixels.push_back(static_cast<std::uint8_t>(i * 4));
  const std::string binary = *encodePgm(image);
  std::string ascii = "P2\n# c\n9 7\n255\n";
  for (std::uint8_t p : image.pixels) ascii += std::to_string(p) + (p % 3 ? " " : "\n");
  std::mt19937 rng(1234);
  int decoded = 0;
  for (const std::string& original : {binary, ascii}) {
    for (int trial = 0; trial < 3000; ++trial) {
      std::string bytes = original;
      const int edits = 1 + static_cast<int>(rng() % 4);
      for (int e = 0; e < edits; ++e) {
        const std::size_t at = rng() % bytes.size();
        switch (rng() % 3) {
          case 0:
            bytes[at] = static_cast<char>(rng());
            break;
          case 1:
            bytes.erase(at, 1 + rng() % 3);
            break;
          default:
            bytes.insert(at, 1, static_cast<char>(rng() % 2 ? ' ' : '0' + rng() % 10));
            break;
        }
        if (bytes.empty()) bytes = "P";
      }
      core::Result<RasterImage> r = decodePgm(bytes, 1000);
      if (r.isOk()) {
        ++decoded;
        ASSERT_EQ(r->pixels.size(), static_cast<std::size_t>(r->width) * r->height);
        ASSERT_LE(static_cast<std::int64_t>(r->width) * r->height, 1000);
      } else {
        ASSERT_FALSE(r.status().message().empty());
        ASSERT_EQ(r.status().message().find('\n'), std::string::npos) << r.status().message();
      }
    }
  }
  EXPECT_GT(decoded, 0);  // some mutations (pixel bytes) stay valid
}

}  // namespace
}  // namespace deltamap::hal
